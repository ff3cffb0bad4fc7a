// The API's reference page from the vendored Swagger UI (frontend_static/vendor/swagger-ui/):
// no CDN, so it works offline and nothing from elsewhere runs on the API's origin.
window.SwaggerUIBundle({ url: "/openapi.json", dom_id: "#swagger-ui", deepLinking: true });
