// One translation unit for energy.cpp and frames.cpp (see model_jerk.cpp): about 23 s instead of 43 s of CPU, under 1.5 GB.
#include "../energy.cpp"
#include "../frames.cpp"
