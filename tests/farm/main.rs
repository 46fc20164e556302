//! Render farms on a real scheduler: `raylit render --shard auto/N` as the tasks of a Slurm job
//! array, submitted with farm/slurm/submit.sh to a single-node cluster that
//! farm/slurm/test-cluster.sh starts in a temporary folder (`slurm`). One test binary:
//! `cargo test --test farm [NAME] -- --nocapture` (the array-vs-one-process timing is printed).
//!
//! Needs root and the Debian packages slurm-wlm and munge (Slurm 22.05). Without them each test
//! prints why it is skipped and passes, except where `CI=true`: there they fail (.ci/run installs
//! the packages).

mod slurm;
