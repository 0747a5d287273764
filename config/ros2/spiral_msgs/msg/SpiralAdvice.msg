# What the rotor model says would make the identified spiral decay (the JSON event's "advice").
# Outcomes: "raise" | "lower" | "already_stable" | "none_within_tables" | "not_applicable".
string hot_spot                       # hot spot the advice is for
string oil_bearing                    # bearing whose oil inlet temperature is meant; "" if none
float64 oil_inlet_temperature_c       # advised oil inlet temperature, degC; NaN when no change is advised
string oil                            # which way the oil temperature should move
float64 speed_rpm                     # advised speed, rpm; NaN when no change is advised
string speed                          # which way the speed should move
float64 from_oil_inlet_temperature_c  # oil inlet temperature the advice starts from, degC; NaN if unknown
float64 from_speed_rpm                # speed the advice starts from, rpm
