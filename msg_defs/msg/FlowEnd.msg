# End of a flow-controlled stream: its publisher sends nothing more on `topic`.
# A consumer has all of the stream once it has processed `published` messages of it.
std_msgs/Header header
string node                 # fully qualified name of the publishing node
string topic                # resolved name of the topic whose stream ended
uint64 published            # messages the node published on that topic in all
string reason               # "complete" (all input done), "stopped" (signal/stop request)
