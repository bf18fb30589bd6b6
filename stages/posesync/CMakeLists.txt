# libtbp_posesync: the PoseSync BEV encoder's geometry and layers (architecture.md §2).
add_library(tbp_posesync SHARED posesync_ops.cc)
target_link_libraries(tbp_posesync PUBLIC tbp_core tbp_labels)
tbp_use_pch(tbp_posesync)
