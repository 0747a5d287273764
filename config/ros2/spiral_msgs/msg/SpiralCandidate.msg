# How well one hot-spot candidate explains the measured spiral (the JSON event's "ranking").
string hot_spot                 # hot-spot name from the rotor model
float64 match_score             # c^2 exp(-(d/3)^2/2) in [0, 1] (c counted as 1 without a shape)
float64 shape_correlation       # correlation c in [0, 1] of the model's bow pattern with the fitted radii; NaN if none
float64 eigenvalue_distance     # distance d of the measured exponent from the candidate's, standard deviations
