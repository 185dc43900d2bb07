# One retrieved gallery entry. The samples are those of the retrieved modalities
# (empty when not asked for or not a retrieved modality).
string object_id
uint32 gallery_id
# Euclidean distance between the query and gallery embeddings.
float32 distance
sensor_msgs/Image vision
sensor_msgs/Image touch
AudioClip audio
