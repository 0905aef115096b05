description: estimation on what real cameras deliver (lens distortion, blur, rolling shutter, specks, light, JPEG, drops) per defect and combined, beside ideal images and the published baselines
runner: imaging.run_imaging_bench
args:
  sections: []   # all profiles; `visarm bench estimation --imaging NAME[,NAME]` picks some
  baselines: true
  profiles:
    distortion: {k1: -0.25}
    blur: {exposure_s: 0.008}
    rolling_shutter: {readout_s: 0.020}
    specks: {hot_pixels: 180, streaks: 20}
    illumination: {illumination: 0.3, illumination_period_s: 3.0}
    smoke: {smoke: 3, smoke_opacity: 0.6}
    jpeg: {jpeg_quality: 85}
    drops: {drop_fraction: 0.05}
    jitter: {stamp_jitter_s: 0.005}
    model_error: {link_length_mm: 3.0, joint_offset_deg: 1.0}
    model_error_uncalibrated: {link_length_mm: 3.0, joint_offset_deg: 1.0, calibrate_model: false}
    # the issue's combined profile
    realistic:
      k1: -0.25
      exposure_s: 0.008
      readout_s: 0.020
      hot_pixels: 180
      streaks: 20
      illumination: 0.3
      illumination_period_s: 3.0
      drop_fraction: 0.05
      jpeg_quality: 85
      link_length_mm: 3.0
      joint_offset_deg: 1.0
