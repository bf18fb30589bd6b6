// What a graph config written for an earlier tbp may still say, read as today's: a node's type
// under the field's old name (`node: "X"`, until the field was called `type`) moves into
// `type`. Parsing (ParseGraphText), merging (MergeOverlay) and building (BuildGraph) all call
// it, so a config file, an overlay and a config made in code with the old field behave alike.
#pragma once

#include <string>

#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp {

// Both fields set to different types is an error naming `where` and the node.
Status AdoptOldTypeField(GraphConfig* config, const std::string& where);

}  // namespace tbp
