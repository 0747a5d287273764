# The model's thermal eigenvalue for one hot-spot candidate (the JSON event's "predicted").
string hot_spot                 # hot-spot name from the rotor model
float64 alpha_per_s             # real part of the thermal eigenvalue, 1/s
float64 spiral_period_s         # period of one turn of the spiral, s
string direction                # "against_rotation" | "with_rotation"
float64 speed_rpm               # speed the prediction was made at, rpm
float64 oil_inlet_temperature_c # oil inlet temperature of the prediction, degC; NaN if unknown
