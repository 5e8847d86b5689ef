// Forwarding header (issue 28): atomic output files live on the utility floor now,
// src/util/atomic_file.h, in namespace vsl::util. Kept for one merge so that new includes
// of this path and the old io:: names still compile; to be removed once every include and
// name is rewritten.
#ifndef VSL_SRC_IO_ATOMIC_FILE_H_
#define VSL_SRC_IO_ATOMIC_FILE_H_

#include "src/util/atomic_file.h"

namespace vsl::io {
using util::AtomicOutput;
using util::CheckOutputPathWritable;
using util::WriteFileAtomic;
}  // namespace vsl::io

#endif  // VSL_SRC_IO_ATOMIC_FILE_H_
