# filled by the temporal_conv3d work
