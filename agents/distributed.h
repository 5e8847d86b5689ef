// Where a process sits in a distributed training run, and the local launcher of
// `vsl train --nproc N`. No LibTorch in this header (the command line includes it); the
// collectives are agents/communicator.h.
//
// Ranks and rendezvous come from the environment, as torch.distributed's env:// reads it:
//   RANK, WORLD_SIZE, LOCAL_RANK          torchrun (and anything that sets them by hand)
//   SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID   srun (SLURM_STEP_NUM_TASKS if set)
//   OMPI_COMM_WORLD_RANK, _SIZE, _LOCAL_RANK     Open MPI's mpirun
//   PMI_RANK, PMI_SIZE                    MPICH / Intel MPI (Hydra)
// The first family that sets a rank wins. With WORLD_SIZE > 1, MASTER_ADDR and MASTER_PORT
// name the rendezvous store (a c10d TCPStore): hosted by rank 0, or, when
// TORCHELASTIC_USE_AGENT_STORE=True (torchrun, and `vsl train --nproc`), by the launcher,
// every rank then being a client under the prefix /worker/attempt_<TORCHELASTIC_RESTART_COUNT>.
// No rank variable at all: a single-process run.
#ifndef VSL_AGENTS_DISTRIBUTED_H_
#define VSL_AGENTS_DISTRIBUTED_H_

#include <functional>
#include <string>
#include <vector>

namespace vsl::agents {

struct DistEnv {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  std::string master_addr;  // store host (world_size > 1)
  int master_port = 0;
  bool agent_store = false;  // the launcher hosts the store; ranks are clients
  std::string store_prefix;  // "/worker/attempt_<n>" under an agent store, else ""
  std::string launcher;      // "torchrun", "slurm", "openmpi", "pmi", "env" or "single"

  bool distributed() const { return world_size > 1; }
  // vsl::InputError naming the variable and its value when one is malformed or missing.
  static DistEnv FromEnvironment();
  // The same from an explicit lookup (tests); get(name) returns nullptr when unset.
  static DistEnv FromLookup(const std::function<const char*(const char*)>& get);
};

// `vsl train --nproc N`: hosts the rendezvous store on 127.0.0.1 (an ephemeral port), starts
// N copies of this executable with `child_args` (argv without --nproc) and the variables of
// an agent-hosted torchrun rank, forwards SIGINT / SIGTERM to them, and waits. When a rank
// fails, the others are given timeout_s + 10 s to stop on their own (they detect it in their
// next collective), then killed. Returns 0 when every rank exits 0, else the exit code of the
// first rank that failed (1 for a signal), after printing which rank failed and how.
int LaunchLocalRanks(int nproc, const std::vector<std::string>& child_args, double timeout_s);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_DISTRIBUTED_H_
