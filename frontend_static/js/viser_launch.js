// The viser scene's way in: a one-time ticket, asked for with the CSRF header (so only a page of
// this origin can have one), then the scene's own page under it. The session cookie alone never
// opens the scene's websocket: cookies are not separated by port (docs/safety.md).
import { post } from "./api.js";

const message = document.getElementById("message");
try {
  const { url } = await post("/api/viz/ticket");
  location.replace(url);
} catch (error) {
  message.textContent = `The scene cannot open: ${error.message}`;
}
