// The precompiled header every target reuses (cmake/TbpHelpers.cmake).
#pragma once
#include <google/protobuf/message.h>
#include <google/protobuf/text_format.h>
#include <tbb/flow_graph.h>
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>
