// [tse.*] tables of a TSE config (configs/tse.toml documents every key): the dataset
// variation ([tse.data], day_simulator.h DatasetOptions) and the speed filling
// ([tse.fill], speed_filling.h FillOptions). Absent tables or keys keep the defaults;
// errors are vsl::InputError "<file>:<line>: key 'tse.<table>.<key>': ...".
#ifndef VSL_SRC_TSE_TSE_CONFIG_H_
#define VSL_SRC_TSE_TSE_CONFIG_H_

#include <optional>

#include "src/io/config.h"
#include "src/tse/day_simulator.h"
#include "src/tse/speed_filling.h"

namespace vsl::tse {

// tse: the [tse] table (std::nullopt: every default).
DatasetOptions ParseDatasetOptions(const std::optional<io::ConfigTable>& tse);
FillOptions ParseFillOptions(const std::optional<io::ConfigTable>& tse);

}  // namespace vsl::tse

#endif  // VSL_SRC_TSE_TSE_CONFIG_H_
