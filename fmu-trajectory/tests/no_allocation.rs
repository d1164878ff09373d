//! The hot path allocates nothing: 1000 communication steps through the FMI layer (set inputs,
//! get outputs, doStep, get outputs) under a counting global allocator.
fmi_export::allocation_test!(fmu_trajectory::Trajectory);
