# The full configuration of a learning run, as YAML text (written once, at the start of the run).
builtin_interfaces/Time stamp
string yaml
