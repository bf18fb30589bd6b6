# libtbp_train: the trainer (train/trainer.h): the whole model as one differentiable
# function, the protocol's losses, training examples and the TBB data pipeline. Not graph
# nodes: `tbp train` and `tbp ablate` call it.
tbp_generate_protos(TBP_TRAIN_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/train_options.proto)
add_library(tbp_train SHARED
  batch_device.cc
  batch_loader.cc
  batch_losses.cc
  host_archive.cc
  losses.cc
  rank_sync.cc
  trainable_model.cc
  training_example.cc
  training_log.cc
  training_state_io.cc
  trainer.cc
  validation_loss.cc
  ${TBP_TRAIN_PROTO_SOURCES})
target_include_directories(tbp_train PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_train PUBLIC tbp_stages tbp_distributed torch TBB::tbb protobuf::libprotobuf PRIVATE nlohmann_json::nlohmann_json)
tbp_use_pch(tbp_train)
