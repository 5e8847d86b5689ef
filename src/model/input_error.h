// Forwarding header (issue 28): InputError, KeyError and FormatValue live on the utility
// floor now, src/util/input_error.h. Kept for one merge so that new includes of this path
// still compile; to be removed once every include names the new path.
#ifndef VSL_SRC_MODEL_INPUT_ERROR_H_
#define VSL_SRC_MODEL_INPUT_ERROR_H_

#include "src/util/input_error.h"

#endif  // VSL_SRC_MODEL_INPUT_ERROR_H_
