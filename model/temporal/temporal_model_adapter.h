// The TemporalModel a plugin registers, made from a short description of its network, so a
// temporal plugin's plugin.cc is its registration only:
//
//   struct GruModel {
//     using Options = GruOptions;      // the message configs write in impl_options
//     using Net = gru::GruTemporalNet; // a torch::nn::ModuleHolder, or a std::shared_ptr to a Module
//     static constexpr const char* kName = "GruTemporalModel";  // what configs write in impl:
//     static constexpr const char* kDoc = "FIERY temporal block + spatial-GRU future prediction";
//     static StatusOr<Net> Build(const Options& options, const TemporalShape& shape);
//     static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& map_feat);
//   };
//   TBP_PLUGIN_ENTRY(registrar) { RegisterTemporalModel<GruModel>(registrar); }
//
// What the adapter adds, the same for every plugin:
//  - Configure keeps a copy of the options; options of another type are an error naming both.
//  - Build turns an exception from the network's constructor (c10::Error or std::exception)
//    into InvalidArgument "<kName>: <what>", so a bad shape is a message, not a crash.
//  - Forward before Build throws "<kName>: Forward before Build".
//  - module() is the built network's module, what the checkpoint saves under "temporal.".
#pragma once

#include <torch/torch.h>

#include <memory>
#include <optional>
#include <type_traits>

#include "core/plugin_api.h"
#include "core/status.h"
#include "model/names/model_namespace.h"
#include "model/temporal/temporal_model.h"

namespace tbp::model {

template <typename T>
struct IsSharedPointer : std::false_type {};
template <typename T>
struct IsSharedPointer<std::shared_ptr<T>> : std::true_type {};

template <typename Model>
class TemporalModelAdapter final : public TemporalModel {
 public:
  using Options = typename Model::Options;
  using Net = typename Model::Net;

  Status Configure(const google::protobuf::Message& options) override {
    const auto* typed = dynamic_cast<const Options*>(&options);
    TBP_RET_CHECK(typed != nullptr, Model::kName << ": options must be "
                                                 << Options::default_instance().GetDescriptor()->full_name() << ", got "
                                                 << options.GetDescriptor()->full_name());
    options_.CopyFrom(*typed);
    return OkStatus();
  }

  Status Build(const TemporalShape& shape) override {
    try {
      TBP_ASSIGN_OR_RETURN(Net net, Model::Build(options_, shape));
      net_.emplace(std::move(net));
    } catch (const c10::Error& e) {
      return InvalidArgumentError(StrCat() << Model::kName << ": " << e.what_without_backtrace());
    } catch (const std::exception& e) {
      return InvalidArgumentError(StrCat() << Model::kName << ": " << e.what());
    }
    return OkStatus();
  }

  std::shared_ptr<torch::nn::Module> module() override {
    if (!net_) return nullptr;
    if constexpr (IsSharedPointer<Net>::value) {
      return *net_;
    } else {
      return net_->ptr();
    }
  }

  torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& map_feat) override {
    TORCH_CHECK(net_.has_value(), Model::kName, ": Forward before Build");
    return Model::Forward(*net_, bev_seq, map_feat);
  }

 private:
  Options options_;
  std::optional<Net> net_;
};

// Registers TemporalModelAdapter<Model> under the TemporalModel interface as Model::kName.
template <typename Model>
void RegisterTemporalModel(PluginRegistrar& registrar) {
  registrar.AddImplementation({kTemporalModelInterface, Model::kName, Model::kDoc, &Model::Options::default_instance(),
                               [] { return std::make_unique<TemporalModelAdapter<Model>>(); }, ""});
}

}  // namespace tbp::model
