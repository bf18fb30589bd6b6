# filled by the temporal_gru work
