# Geometry every part uses: the BEV grid (bev_grid.h, header-only), rigid transforms,
# quaternions and yaw-only poses (rigid.h), and their proto and tensor forms.
#
# libtbp_rigid: rigid.cc alone, torch-free (Eigen), so the nuScenes reader links it.
add_library(tbp_rigid SHARED rigid.cc)
target_include_directories(tbp_rigid PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_rigid PUBLIC tbp_util Eigen3::Eigen)

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# libtbp_geometry: the RigidTransform message and 4x4 tensors to and from the maths.
add_library(tbp_geometry SHARED
  rigid_transform.cc
  matrix_tensor.cc)
target_include_directories(tbp_geometry PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_geometry PUBLIC tbp_rigid tbp_core torch Eigen3::Eigen)
tbp_use_pch(tbp_geometry)
