# One monitor event, mirroring the warning JSON of INTERFACES.md ("Outputs").
# Optional JSON values map to NaN (numbers), "" (strings) or a has_ flag (has_measured,
# has_identified, has_advice) set to false.
builtin_interfaces/Time stamp   # sample time of the evaluation (trace time in replay)
string machine                  # machine id
string level                    # "normal" | "watch" | "warning" | "alarm"
string previous_level           # the level before this event
string kind                     # "spiral" | "model_advisory" | "data_quality"
string[] probes                 # probe ids the finding rests on
bool has_measured               # false when the JSON "measured" is null
float64 growth_rate_per_s       # measured growth rate alpha, 1/s
float64[2] growth_rate_ci95     # its 95% interval, 1/s
float64 spiral_period_s         # measured spiral period, s; NaN when no rotation is established
string direction                # "against_rotation" | "with_rotation" | "" (none established)
float64 amplitude_um_pp         # current 1X amplitude of the leading probe, um pp
float64 fit_window_s            # length of the data window the fit rests on, s
uint32 samples                  # number of samples in the fit
SpiralPrediction[] predicted    # one per hot-spot candidate
float64 time_to_danger_s        # projected time to the danger amplitude, s; NaN if none
string reason                   # why it was emitted (the JSON "reason": "level", "diagnosis", ...)
string best_candidate           # hot spot with the highest match score; "" when none
SpiralCandidate[] ranking       # every candidate's match with the measured spiral, best first
bool has_identified             # false when the JSON "identified" is absent
string identified_hot_spot      # hot spot p and q were identified for ("" when none)
float64 identified_p            # identified p [-] (p* [s^2] for the acceleration law); NaN when none
float64 identified_q_per_s      # identified heat-removal parameter q, 1/s; NaN when none
float64 threshold_p_over_q      # stability threshold p/q at this speed, s; NaN when none
float64 stability_margin        # 1 - (p/q)/threshold: > 0 stable, < 0 unstable; NaN when none
bool has_advice                 # false when the JSON "advice" is absent
SpiralAdvice advice             # what the model says would make the spiral decay
string[] changes                # material changes since the operator was last told (diagnosis events)
string message                  # one sentence for an operator
string event_json               # the complete JSON event (all extra fields), for lossless tools
