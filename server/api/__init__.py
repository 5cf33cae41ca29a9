"""The HTTP and WebSocket interface: REST routers, the watch and console sockets, auth,
pairing, TLS, and static hosting of web/ and watch_app/."""
