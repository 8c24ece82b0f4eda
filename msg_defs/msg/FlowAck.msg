# Credit of a flow-controlled consumer (replay paces itself on these, never on sleep).
std_msgs/Header header
string node                 # fully qualified name of the consuming node
string topic                # topic the count is for
uint64 processed            # messages of that topic processed since the consumer started
bool final                  # true in the consumer's last ack (it is shutting down)
uint32 matched_publishers   # publishers the consumer's subscription of that topic has matched (its reader side of the DDS match)
uint32 inputs               # flow-controlled input topics the consumer has subscribed (a producer waits for an ack on each before it publishes; 0: not said)
