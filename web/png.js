// A PNG decoder for the maps the API serves (8- or 16-bit gray, gray+alpha, RGB, RGBA; not
// interlaced, not palette): the browser's own image decoding drops 16-bit samples to 8 bits,
// which is too coarse for data maps. Inflate is the browser's DecompressionStream("deflate").
// Returns {width, height, channels, data: Float32Array of v / (2^bits - 1), interleaved, rows
// top first}.

const SIGNATURE = [137, 80, 78, 71, 13, 10, 26, 10];
const CHANNELS = { 0: 1, 2: 3, 4: 2, 6: 4 };

async function inflate(bytes) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function paeth(a, b, c) {
  const p = a + b - c;
  const pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

export async function decodePng(buffer) {
  const bytes = new Uint8Array(buffer);
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  for (let i = 0; i < 8; ++i)
    if (bytes[i] !== SIGNATURE[i]) throw new Error("not a PNG file");
  let width = 0, height = 0, depth = 0, type = -1;
  const idat = [];
  for (let at = 8; at + 8 <= bytes.length;) {
    const length = view.getUint32(at);
    const name = String.fromCharCode(...bytes.subarray(at + 4, at + 8));
    const body = bytes.subarray(at + 8, at + 8 + length);
    if (name === "IHDR") {
      width = view.getUint32(at + 8);
      height = view.getUint32(at + 12);
      depth = body[8];
      type = body[9];
      if (body[12] !== 0) throw new Error("interlaced PNG files are not supported");
    } else if (name === "IDAT") {
      idat.push(body);
    } else if (name === "IEND") {
      break;
    }
    at += 12 + length;
  }
  const channels = CHANNELS[type];
  if (!channels || (depth !== 8 && depth !== 16))
    throw new Error(`PNG colour type ${type}, ${depth} bits: not a map this page reads`);
  const raw = await inflate(new Uint8Array(await new Blob(idat).arrayBuffer()));
  const bpp = channels * (depth / 8);  // bytes per pixel
  const stride = width * bpp;
  if (raw.length < height * (stride + 1)) throw new Error("PNG data is cut short");
  const pixels = new Uint8Array(height * stride);
  for (let y = 0; y < height; ++y) {
    const filter = raw[y * (stride + 1)];
    const src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const out = pixels.subarray(y * stride, (y + 1) * stride);
    const up = y > 0 ? pixels.subarray((y - 1) * stride, y * stride) : null;
    for (let i = 0; i < stride; ++i) {
      const a = i >= bpp ? out[i - bpp] : 0;
      const b = up ? up[i] : 0;
      const c = up && i >= bpp ? up[i - bpp] : 0;
      let v = src[i];
      switch (filter) {
        case 0: break;
        case 1: v += a; break;
        case 2: v += b; break;
        case 3: v += (a + b) >> 1; break;
        case 4: v += paeth(a, b, c); break;
        default: throw new Error(`PNG filter ${filter} is not defined`);
      }
      out[i] = v & 255;
    }
  }
  const count = width * height * channels;
  const data = new Float32Array(count);
  if (depth === 16) {
    for (let i = 0; i < count; ++i) data[i] = ((pixels[2 * i] << 8) | pixels[2 * i + 1]) / 65535;
  } else {
    for (let i = 0; i < count; ++i) data[i] = pixels[i] / 255;
  }
  return { width, height, channels, data };
}
