# One executed rollout of a learning run, written before the update that uses it.
builtin_interfaces/Time stamp
uint32 update                # index of the update this rollout feeds (0-based)
uint32 index                 # rollout index within the update
string strategy              # standard | relevant | dual
uint32 r                     # coordination dimension when the rollout was drawn
string status                # ok | refused (safety gate) | failed (worker lost)
string detail                # why, when status is not ok
string worker                # namespace of the simulator (or robot) that executed it
uint32 n_dof
uint32 n_steps
float64[] parameters         # explored latent parameters A + eps, r x P, row-major
float64[] noise              # eps, r x P, row-major
float64[] theta              # full-space DMP weights sent to the generator, d x n_basis
float64[] theta_e            # second-layer weights, d x n_exc (empty unless dual)
float64[] t                  # executed trajectory: times (s), n_steps
float64[] q                  # positions, n_steps x n_dof, row-major
float64[] qd
float64[] qdd
float64[] effort
float64[] cost               # immediate cost per timestep, n_steps
float64 total_cost
string[] term_names          # the task's named cost terms, in order (empty when not scored: refused, failed)
float64[] terms              # their immediate costs, len(term_names) x n_steps, row-major; cost is their sum
string[] error_names         # the task's distances, e.g. "via 1", "goal" or "rms", "max"
float64[] errors             # one per name, in metres (radians where the name ends in " (rad)"); NaN if unknown
