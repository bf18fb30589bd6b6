# filled by the temporal_stpt work
