"""The paper's mathematics, ROS-free (numpy and scipy only): kernels and the DMP (Eqs. 1-5), fitting a recorded
demonstration, exploration strategies, PI2 / PI2-CMA, coordination matrices and CMU (Algorithm 1), the learner
(ask/tell), circle geometry, argument validation, and where the package's data files are."""
