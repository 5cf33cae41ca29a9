"""The HTTP and WebSocket interface: REST routers, the watch and console sockets, auth,
pairing, TLS, and static hosting of server/web/ and server/watch_app/."""
