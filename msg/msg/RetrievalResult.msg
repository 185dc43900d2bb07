# The answer to one query: the k nearest gallery entries, nearest first.
std_msgs/Header header
# Canonical query modality or pair ("vision", "touch", "audio", "vision+touch", ...).
string query
# Canonical retrieval modality or pair.
string retrieval
Match[] matches
float32 inference_ms
# False when the best match is farther than the rejection distance: an object
# the gallery does not hold (the matches are still the nearest entries).
bool known
# The rejection distance applied; 0 when none applies (reject_unknown false, or
# no calibrated threshold for this configuration): then known is true.
float32 unknown_threshold
# Which enrolled senses the query was compared with: "all" (every pair of a
# query sense and an enrolled sense, fused) or "cross_modal" (the retrieval
# senses only, the paper's ranking). The senses of the query are `query`.
string evidence
# The tactile topics whose frames were the touch query (as named in the
# tactile_topics parameter; several when more than one finger was in contact);
# empty when the query has no touch, or when a /retrieve request gave the frame.
string[] touch_topics
