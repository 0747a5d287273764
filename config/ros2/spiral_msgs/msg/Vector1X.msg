# One 1X vibration vector of one probe (INTERFACES.md "Inputs").
builtin_interfaces/Time stamp   # sample time of the 1X vector
string machine                  # machine id, e.g. "tg1"
string probe                    # probe id from the machine config, e.g. "B8X"
float64 speed_rpm               # shaft speed at the sample, rpm
float64 amplitude_um_pp         # 1X amplitude, micrometres peak-to-peak
float64 phase_lag_deg           # 1X phase lag in degrees, any real value (wrapped on input)
