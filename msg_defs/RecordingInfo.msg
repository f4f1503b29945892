# Metadata of a recorded demonstration (written once, at the start of the recording).
builtin_interfaces/Time stamp
string robot                 # robot model name or URDF path, as the recorder was told
string topic                 # the joint-state topic that was recorded
string[] joint_names         # joints of interest, in the order used by fit
float64 rate                 # nominal sample rate of the source (Hz), 0 if unknown
string note                  # free text (how the recording was started, software version)
