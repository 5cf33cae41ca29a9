"""The HTTP and WebSocket interface: REST routers (their answers typed by the *_responses
modules), the watch and console sockets, auth, pairing, TLS, and static hosting of
server/web/ and server/watch_app/."""
