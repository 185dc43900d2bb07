# Parameters of the vat-cmr node (ROS 2 params-file format).
# Use: vat-cmr node --params-file config/vat_cmr.yaml  (or --ros-args --params-file ...)
# Command-line -p name:=value overrides these. This block is the node /vat_cmr; under
# a namespace name it /ns/vat_cmr or /**/vat_cmr (see docs/ros2.md, parameter files).
# models, gallery, rmw, audio_sample_rate_hz, audio_channels, audio_encoding,
# audio_buffer_s, the three *_configuration, tactile_topics and use_sim_time are read only at start-up.
vat_cmr:
  ros__parameters:
    # Directory of model bundles (onnx/models/<name>/bundle.json): the open-world default, which finds enrolled objects it never saw; onnx/models/paper holds the bundles trained on the 20 catalogue objects, onnx/models/robust those trained on half-robot samples (onnx/models/robust/README.md).
    models: "onnx/models"
    # Gallery searched and enrolled into: an SQLite file path, or a postgresql:// URL (a fleet's shared gallery, see docs/fleet.md; give its password in PGPASSWORD, since parameters are readable by peers); empty = the default gallery (the 20 catalogue objects, built on first start in ~/.cache/vat-cmr/galleries); a new path starts an empty gallery.
    gallery: ""
    # Refuse /enroll and /gallery/remove (a deployed robot's fixed gallery); /retrieve and /gallery/list still answer.
    gallery_read_only: false
    # Cap on gallery entries per object: an /enroll that would pass it is refused (remove entries first); 0 = no cap.
    max_entries_per_object: 100
    # Default number of matches (a request's k = 0 uses this).
    top_k: 5
    # Latest topic samples older than this are not used for queries.
    max_sample_age_s: 2.0
    # Service mapping: auto (from RMW_IMPLEMENTATION), fastrtps (Enhanced) or cyclonedds.
    rmw: "auto"
    # Sample rate of /audio (AudioData carries none); /audio_info overrides it.
    audio_sample_rate_hz: 16000
    # Channels of /audio (interleaved); /audio_info overrides it.
    audio_channels: 1
    # PCM format of /audio: S16LE or F32LE; /audio_info overrides it.
    audio_encoding: "S16LE"
    # Seconds of recent audio kept (bounded ring buffer).
    audio_buffer_s: 3.0
    # Seconds of audio from the impact onset used as a query.
    audio_window_s: 1.0
    # Retrieved on tactile contact onset; empty disables.
    touch_configuration: "touch->vision+audio"
    # Retrieved on audio impact onset; empty disables.
    audio_configuration: "audio->vision+touch"
    # Retrieved from the camera at vision_rate_hz; empty disables.
    vision_configuration: "vision->touch+audio"
    # Cap on continuous vision retrievals per second (0 disables).
    vision_rate_hz: 1.0
    # Continuous results on ~/retrieval carry the matches' stored samples.
    include_samples: false
    # Which enrolled senses a query is compared with: all (every pair of a query sense and an enrolled sense, fused by the bundles' fitted weights) or cross_modal (the retrieval senses only: the paper's ranking).
    evidence: "all"
    # Answer known: false when the best match is farther than the rejection distance (false = every result is known).
    reject_unknown: true
    # Multiplies each configuration's calibrated rejection distance (bundle.json unknown_rejection): above 1 accepts farther matches as known, below 1 rejects more.
    unknown_threshold_scale: 1.0
    # Which calibrated unknown-object thresholds apply: nominal (read on validation objects under nominal sensing: bundle.json's top-level thresholds) or a profile in bundle.json sensing_profiles, e.g. robot (read on the same objects under robot-like sensing: far fewer known objects called unknown there, more unknown ones called known). Encoders and weights do not change; unknown_threshold_scale still applies.
    sensing_profile: "nominal"
    # Rejection distance for every configuration instead of the calibrated ones (0 = calibrated); unknown_threshold_scale still applies.
    unknown_threshold: 0.0
    # Always render ~/retrieval/image (the query beside its matches), even with no subscriber; otherwise only while something subscribes.
    retrieval_image: false
    # Contact onset: mean absolute grey difference from the resting background (0..1); generator contacts give 0.019-0.031.
    touch_onset_threshold: 0.012
    # Adaptation rate of the tactile resting background while not in contact.
    touch_background_alpha: 0.05
    # Impact onset: short-term energy over the background energy.
    audio_onset_ratio: 6.0
    # Impact onset: minimum short-term RMS (full scale 1.0).
    audio_onset_min_rms: 0.01
    # Minimum time between two onsets of the same modality (of the same tactile topic).
    onset_refractory_s: 1.0
    # Tactile topics (sensor_msgs/Image), one per finger or pad: a contact onset on any of them triggers touch_configuration.
    tactile_topics: ["tactile/image_raw"]
    # One event, one query: a contact onset and an impact onset at most this far apart are queried once, with touch and sound together, when the sound is in (a contact is held this long for it); a contact or impact query without the other also takes the latest camera frame (at most max_sample_age_s old). The result's query names the senses used. 0 = each onset queries its configuration's senses alone.
    query_window_s: 0.0
    # A touch query also uses the frames of the other tactile topics in contact whose latest frame is at most this old (their query embeddings are averaged); 0 = only the topic that fired.
    touch_query_window_s: 0.2
    # Follow /clock (simulated time, e.g. bag play --clock) instead of the system clock: results, /diagnostics and header-less audio chunks are stamped in that time.
    use_sim_time: false
