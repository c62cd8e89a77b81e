# foxglove_msgs/PackedElementField: one field inside each element of a packed byte array.
uint8 UNKNOWN=0
uint8 UINT8=1
uint8 INT8=2
uint8 UINT16=3
uint8 INT16=4
uint8 UINT32=5
uint8 INT32=6
uint8 FLOAT32=7
uint8 FLOAT64=8

# Field name.
string name

# Byte offset of the field inside an element.
uint32 offset

# One of the constants above.
uint8 type
