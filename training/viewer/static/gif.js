// Recording the world panels as an animated GIF, in the page (no library): each captured
// frame is scaled down, mapped to a fixed 6x7x6 colour cube and LZW-coded at once.
"use strict";

const GIF_WIDTH = 640;
const GIF_FPS = 10;
const GIF_MAX_FRAMES = 600;

// The fixed palette: 252 colours of a 6 (red) x 7 (green) x 6 (blue) cube, then 4 greys.
function gifPalette() {
  const bytes = new Uint8Array(768);
  let k = 0;
  for (let r = 0; r < 6; r++) for (let g = 0; g < 7; g++) for (let b = 0; b < 6; b++) {
    bytes[k++] = Math.round((r * 255) / 5);
    bytes[k++] = Math.round((g * 255) / 6);
    bytes[k++] = Math.round((b * 255) / 5);
  }
  for (const v of [64, 128, 192, 230]) { bytes[k++] = v; bytes[k++] = v; bytes[k++] = v; }
  return bytes;
}

function gifIndices(rgba) {
  const out = new Uint8Array(rgba.length / 4);
  for (let i = 0, p = 0; i < out.length; i++, p += 4) {
    const a = rgba[p + 3] / 255;  // transparent pixels are white paper
    const r = rgba[p] * a + 255 * (1 - a), g = rgba[p + 1] * a + 255 * (1 - a);
    const b = rgba[p + 2] * a + 255 * (1 - a);
    out[i] = Math.round((r * 5) / 255) * 42 + Math.round((g * 6) / 255) * 6 + Math.round((b * 5) / 255);
  }
  return out;
}

// GIF's variable-width LZW of 8-bit indices, as sub-blocks of at most 255 bytes.
function gifLzw(indices) {
  const minSize = 8, clear = 256, end = 257;
  const bytes = [];
  let size = minSize + 1, next = end + 1, acc = 0, bits = 0;
  let table = new Map();
  const emit = (code) => {
    acc |= code << bits;
    bits += size;
    while (bits >= 8) { bytes.push(acc & 255); acc >>>= 8; bits -= 8; }
  };
  emit(clear);
  let prefix = indices[0];
  for (let i = 1; i < indices.length; i++) {
    const k = indices[i];
    const key = prefix * 256 + k;
    const code = table.get(key);
    if (code !== undefined) { prefix = code; continue; }
    emit(prefix);
    if (next < 4096) {
      table.set(key, next++);
      if (next > 1 << size && size < 12) size++;
    } else {
      emit(clear);
      table = new Map();
      size = minSize + 1;
      next = end + 1;
    }
    prefix = k;
  }
  emit(prefix);
  if (next === 1 << size && size < 12) size++;  // the decoder adds an entry on this code
  emit(end);
  if (bits > 0) bytes.push(acc & 255);
  const out = [minSize];
  for (let i = 0; i < bytes.length; i += 255) {
    const block = bytes.slice(i, i + 255);
    out.push(block.length, ...block);
  }
  out.push(0);
  return out;
}

class GifRecorder {
  constructor() { this.frames = []; this.timer = null; this.width = 0; this.height = 0; }

  get recording() { return this.timer !== null; }

  // Capture the world panels every 1 / GIF_FPS s until `stop` (or GIF_MAX_FRAMES).
  start() {
    this.frames = [];
    this.capture();
    this.timer = setInterval(() => {
      if (this.frames.length >= GIF_MAX_FRAMES) this.stop();
      else this.capture();
    }, 1000 / GIF_FPS);
  }

  capture() {
    const panels = [...document.querySelectorAll("#panels canvas")];
    if (!panels.length || !panels[0].width) return;
    const total = panels.reduce((sum, c) => sum + c.width, 0);
    const scale = Math.min(1, GIF_WIDTH / total);
    if (!this.frames.length) {
      this.width = Math.max(1, Math.round(total * scale));
      this.height = Math.max(1, Math.round(Math.max(...panels.map((c) => c.height)) * scale));
    }
    const canvas = document.createElement("canvas");
    canvas.width = this.width; canvas.height = this.height;
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, this.width, this.height);
    let x = 0;
    for (const c of panels) {
      ctx.drawImage(c, x, 0, c.width * scale, c.height * scale);
      x += c.width * scale;
    }
    const pixels = ctx.getImageData(0, 0, this.width, this.height).data;
    this.frames.push(gifLzw(gifIndices(pixels)));
  }

  // Stop capturing; the GIF's bytes (null when nothing was captured).
  stop() {
    clearInterval(this.timer);
    this.timer = null;
    if (!this.frames.length) return null;
    const w = this.width, h = this.height, delay = Math.round(100 / GIF_FPS);
    const head = [..."GIF89a"].map((c) => c.charCodeAt(0));
    head.push(w & 255, w >> 8, h & 255, h >> 8, 0xf7, 0, 0);
    const parts = [Uint8Array.from(head), gifPalette()];
    const loop = [0x21, 0xff, 11, ..."NETSCAPE2.0"].map((c) => (typeof c === "string" ? c.charCodeAt(0) : c));
    parts.push(Uint8Array.from([...loop, 3, 1, 0, 0, 0]));
    for (const data of this.frames) {
      parts.push(Uint8Array.from([0x21, 0xf9, 4, 0, delay & 255, delay >> 8, 0, 0]));
      parts.push(Uint8Array.from([0x2c, 0, 0, 0, 0, w & 255, w >> 8, h & 255, h >> 8, 0]));
      parts.push(Uint8Array.from(data));
    }
    parts.push(Uint8Array.from([0x3b]));
    const bytes = new Uint8Array(parts.reduce((n, p) => n + p.length, 0));
    let at = 0;
    for (const p of parts) { bytes.set(p, at); at += p.length; }
    return bytes;
  }
}
