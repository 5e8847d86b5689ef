// The `vsl` subcommands (DESIGN.md section 4). One file per subcommand, each thin: it
// parses its own command line (CLI11) and calls into the libraries. Each returns the exit
// code; vsl::InputError escaping a command becomes exit 2, any other exception exit 1.
#ifndef VSL_TOOLS_COMMANDS_H_
#define VSL_TOOLS_COMMANDS_H_

namespace vsl::tools {

int RunSimulate(int argc, char** argv);
int RunBench(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunExport(int argc, char** argv);
int RunEvaluate(int argc, char** argv);
int RunPlan(int argc, char** argv);
int RunAnalyze(int argc, char** argv);
int RunMicrosim(int argc, char** argv);
int RunTse(int argc, char** argv);
int RunCalibrate(int argc, char** argv);

}  // namespace vsl::tools

#endif  // VSL_TOOLS_COMMANDS_H_
