// Forwarding header (issue 28): the TSE trainer family lives in agents/tse/ now. Kept for
// one merge so that new includes of this path still compile; to be removed afterwards.
#ifndef VSL_AGENTS_TSE_TRAINER_FORWARD_H_
#define VSL_AGENTS_TSE_TRAINER_FORWARD_H_

#include "agents/tse/trainer.h"

#endif  // VSL_AGENTS_TSE_TRAINER_FORWARD_H_
