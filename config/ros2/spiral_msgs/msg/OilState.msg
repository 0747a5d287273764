# Oil supply state of one bearing (INTERFACES.md "Inputs").
builtin_interfaces/Time stamp
string machine
string bearing                  # bearing id from the machine config, e.g. "B8"
float64 inlet_temperature_c     # oil inlet temperature, degC
float64 flow_l_min              # oil flow, litres per minute; NaN when not measured
