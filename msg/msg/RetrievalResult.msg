# The answer to one query: the k nearest gallery entries, nearest first.
std_msgs/Header header
# Canonical query modality or pair ("vision", "touch", "audio", "vision+touch", ...).
string query
# Canonical retrieval modality or pair.
string retrieval
Match[] matches
float32 inference_ms
