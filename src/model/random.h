// Forwarding header (issue 28): the random-number helpers live on the utility floor now,
// src/util/random.h. Kept for one merge so that new includes of this path still compile; to
// be removed once every include names the new path.
#ifndef VSL_SRC_MODEL_RANDOM_H_
#define VSL_SRC_MODEL_RANDOM_H_

#include "src/util/random.h"

#endif  // VSL_SRC_MODEL_RANDOM_H_
