//! The integration tests, one binary: each module is one area (its own docs say what it
//! checks). One binary links the crate once; `support` holds what several modules share, among
//! it the counting allocator every allocation test reads (it only counts on a thread that asks).

mod support;

mod alloc_free;
mod checked_on_load;
mod compare_shards;
mod compat;
mod concurrent_writers;
mod damaged_inputs;
mod demonstrations;
mod determinism;
mod docs_tables;
mod dqn;
mod dqn_alloc;
mod dqn_guide;
mod dqn_layer_norm;
mod dqn_munchausen;
mod dqn_quantile;
mod experiment_cli;
mod experiment_resume;
mod first_hour;
mod full_disk;
mod fuzz;
mod mcap_cdr;
mod mcap_cli;
mod mcap_file;
mod mcap_python;
mod mcap_rviz;
mod module_graph;
mod planner;
mod pqn;
mod properties;
mod python_binding;
mod qtable;
mod reward_terms;
mod robot_alloc;
mod robots;
mod rviz_ros1;
mod scenarios;
mod signals;
mod sim_alloc;
mod slurm;
mod voronoi;
