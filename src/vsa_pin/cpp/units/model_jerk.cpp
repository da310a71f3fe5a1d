// One translation unit for model.cpp and jerk.cpp: each compile of a Pinocchio algorithm spends most of its time on
// Pinocchio's headers, so two light algorithms share one compile (about 27 s instead of 41 s of CPU, under 1.5 GB).
#include "../model.cpp"
#include "../jerk.cpp"
