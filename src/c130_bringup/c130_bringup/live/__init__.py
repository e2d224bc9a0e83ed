"""The live view: a Foxglove WebSocket server and a page in the browser, fed by the
live node from DDS or by replay from a bag."""
