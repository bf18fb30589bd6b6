// Compiles the precompiled header once (cmake/TbpHelpers.cmake); nothing else.
