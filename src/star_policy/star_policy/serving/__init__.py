"""Remote policy serving over openpi's websocket protocol: the server (star-serve), the node's
client, and the wire format they share."""
