"""Gait events: foot contact from FSR or a contact channel and the paper's phase labels (:mod:`.contact`),
foot-off and foot-strike from a foot-mounted IMU (:mod:`.foot_imu`), and each swing's rise and travel from it
(:mod:`.displacement`)."""
