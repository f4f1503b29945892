# The state of a learning run after one update (written after the update's rollouts).
builtin_interfaces/Time stamp
uint32 update                # number of updates done (0: the initial policy)
float64 noise_free_cost      # total cost of the noise-free policy before this update's exploration
uint32 r                     # coordination dimension after the update
uint32 n_dof
float64[] k_co               # coordination matrix after the update, n_dof x r, row-major
float64[] sigma              # singular values of the CMU excitation (empty unless cmu)
bool dropped                 # whether CMU dropped a DoF in this update
float64[] covariance_diag    # exploration variances, r x P, row-major
float64[] mean               # learned latent parameters, r x P, row-major
float64[] rollout_costs      # total costs of this update's rollouts
