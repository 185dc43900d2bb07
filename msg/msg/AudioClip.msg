# A clip of PCM audio with its format.
std_msgs/Header header
# Samples per second, per channel.
uint32 sample_rate
uint8 channels
# "S16LE" (signed 16-bit little-endian) or "F32LE" (32-bit float little-endian), interleaved.
string encoding
uint8[] data
