# libtbp_backbone: ResNet-18/34/50/101 + FPN as plain LibTorch modules (no graph needed),
# with torchvision-compatible parameter/buffer names, and a checked state_dict loader.
add_library(tbp_backbone SHARED
  resnet.cc
  fpn.cc
  tiny_backbone.cc
  state_dict_io.cc)
target_link_libraries(tbp_backbone PUBLIC torch tbp_core tbp_distributed)
target_include_directories(tbp_backbone PUBLIC ${CMAKE_SOURCE_DIR})
tbp_use_pch(tbp_backbone)
