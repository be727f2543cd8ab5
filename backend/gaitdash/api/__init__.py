"""The HTTP and WebSocket API: FastAPI app factory, routers, schemas, one error shape."""
