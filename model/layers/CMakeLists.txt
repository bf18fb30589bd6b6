# libtbp_layers: building blocks several models share (ConvBnRelu).
add_library(tbp_layers SHARED conv_bn_relu.cc)
target_include_directories(tbp_layers PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_layers PUBLIC torch tbp_distributed)
tbp_use_pch(tbp_layers)
