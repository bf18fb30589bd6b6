
sample_ascene_a"	bad image*decode