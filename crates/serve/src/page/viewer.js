// A small WebGL viewer for heatseek's compact meshes ("HSM1": counts, f32 positions,
// u32 triangles): flat-ish Lambert shading from per-vertex normals, orbit by drag or
// arrow keys, zoom by wheel or +/-.
"use strict";
(function () {
  function parseCompact(buf) {
    const dv = new DataView(buf);
    if (buf.byteLength < 12 || String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3)) !== "HSM1") {
      throw new Error("not a heatseek compact mesh");
    }
    const n = dv.getUint32(4, true), m = dv.getUint32(8, true);
    if (buf.byteLength !== 12 + 12 * n + 12 * m) throw new Error("truncated compact mesh");
    const pos = new Float32Array(buf.slice(12, 12 + 12 * n));
    const idx = new Uint32Array(buf.slice(12 + 12 * n));
    return { positions: pos, indices: idx, vertices: n, faces: m };
  }

  function normals(pos, idx) {
    const nrm = new Float32Array(pos.length);
    for (let f = 0; f < idx.length; f += 3) {
      const a = idx[f] * 3, b = idx[f + 1] * 3, c = idx[f + 2] * 3;
      const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
      const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (const i of [a, b, c]) { nrm[i] += nx; nrm[i + 1] += ny; nrm[i + 2] += nz; }
    }
    return nrm;
  }

  const VS = `attribute vec3 p; attribute vec3 n; uniform mat4 mv; uniform mat4 pr;
    varying vec3 vn; void main() { vn = mat3(mv) * n; gl_Position = pr * mv * vec4(p, 1.0); }`;
  const FS = `precision mediump float; varying vec3 vn; void main() {
    vec3 nn = normalize(vn); if (!gl_FrontFacing) nn = -nn;
    float key = max(dot(nn, normalize(vec3(-0.4, 0.6, 0.7))), 0.0);
    float fill = max(dot(nn, normalize(vec3(0.6, -0.2, 0.5))), 0.0);
    vec3 base = vec3(0.45, 0.62, 0.86);
    gl_FragColor = vec4(base * (0.25 + 0.65 * key + 0.25 * fill), 1.0); }`;

  function mul(a, b) {
    const o = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
      let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k]; o[i * 4 + j] = s;
    }
    return o;
  }
  function rotX(t) { const c = Math.cos(t), s = Math.sin(t); return new Float32Array([1,0,0,0, 0,c,s,0, 0,-s,c,0, 0,0,0,1]); }
  function rotY(t) { const c = Math.cos(t), s = Math.sin(t); return new Float32Array([c,0,-s,0, 0,1,0,0, s,0,c,0, 0,0,0,1]); }
  function translate(x, y, z) { return new Float32Array([1,0,0,0, 0,1,0,0, 0,0,1,0, x,y,z,1]); }
  function scale(s) { return new Float32Array([s,0,0,0, 0,s,0,0, 0,0,s,0, 0,0,0,1]); }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect,0,0,0, 0,f,0,0, 0,0,(far + near) * nf,-1, 0,0,2 * far * near * nf,0]);
  }

  function Viewer(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl", { antialias: true });
    this.gl = gl;
    this.yaw = 0.5; this.pitch = 0.35; this.dist = 2.6;
    this.mesh = null;
    if (!gl) { this.error = "WebGL is not available in this browser"; return; }
    this.uint32 = !!gl.getExtension("OES_element_index_uint");
    const sh = (type, src) => { const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); return s; };
    const prog = gl.createProgram();
    gl.attachShader(prog, sh(gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, sh(gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    this.prog = prog;
    this.loc = { p: gl.getAttribLocation(prog, "p"), n: gl.getAttribLocation(prog, "n"),
                 mv: gl.getUniformLocation(prog, "mv"), pr: gl.getUniformLocation(prog, "pr") };
    this.bind();
    this.draw();
  }

  Viewer.prototype.bind = function () {
    const c = this.canvas;
    let drag = null;
    c.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); });
    c.addEventListener("pointerup", () => { drag = null; });
    c.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.yaw += (e.clientX - drag[0]) * 0.01; this.pitch += (e.clientY - drag[1]) * 0.01;
      this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch));
      drag = [e.clientX, e.clientY]; this.draw();
    });
    c.addEventListener("wheel", (e) => { e.preventDefault(); this.zoom(e.deltaY > 0 ? 1.1 : 1 / 1.1); }, { passive: false });
    c.addEventListener("keydown", (e) => {
      const step = 0.15;
      const k = e.key;
      if (k === "ArrowLeft") this.yaw -= step;
      else if (k === "ArrowRight") this.yaw += step;
      else if (k === "ArrowUp") this.pitch = Math.max(-1.5, this.pitch - step);
      else if (k === "ArrowDown") this.pitch = Math.min(1.5, this.pitch + step);
      else if (k === "+" || k === "=") { this.zoom(1 / 1.1); e.preventDefault(); return; }
      else if (k === "-" || k === "_") { this.zoom(1.1); e.preventDefault(); return; }
      else if (k === "0") { this.yaw = 0.5; this.pitch = 0.35; this.dist = 2.6; }
      else return;
      e.preventDefault(); this.draw();
    });
  };

  Viewer.prototype.zoom = function (f) { this.dist = Math.max(0.5, Math.min(20, this.dist * f)); this.draw(); };

  // Shows a compact mesh (ArrayBuffer): centred, scaled to a unit sphere.
  Viewer.prototype.show = function (buf) {
    const m = parseCompact(buf);
    const gl = this.gl;
    if (!gl) throw new Error(this.error);
    if (!this.uint32 && m.vertices > 65535) throw new Error("this browser's WebGL cannot draw meshes over 65535 vertices");
    const p = m.positions;
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < p.length; i += 3) for (let j = 0; j < 3; j++) { lo[j] = Math.min(lo[j], p[i + j]); hi[j] = Math.max(hi[j], p[i + j]); }
    const c = [0, 1, 2].map((j) => (lo[j] + hi[j]) / 2);
    let r = 0;
    for (let i = 0; i < p.length; i += 3) {
      const dx = p[i] - c[0], dy = p[i + 1] - c[1], dz = p[i + 2] - c[2];
      r = Math.max(r, Math.sqrt(dx * dx + dy * dy + dz * dz));
    }
    const nrm = normals(p, m.indices);
    const pb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, pb); gl.bufferData(gl.ARRAY_BUFFER, p, gl.STATIC_DRAW);
    const nb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, nb); gl.bufferData(gl.ARRAY_BUFFER, nrm, gl.STATIC_DRAW);
    const ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
    const idx = this.uint32 ? m.indices : new Uint16Array(m.indices);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
    if (this.mesh) { gl.deleteBuffer(this.mesh.pb); gl.deleteBuffer(this.mesh.nb); gl.deleteBuffer(this.mesh.ib); }
    this.mesh = { pb, nb, ib, count: idx.length, type: this.uint32 ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT,
                  centre: c, radius: r > 0 && isFinite(r) ? r : 1 };
    this.draw();
    return m;
  };

  Viewer.prototype.draw = function () {
    const gl = this.gl;
    if (!gl) return;
    const c = this.canvas;
    const w = c.clientWidth || c.width, h = c.clientHeight || c.height;
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    gl.viewport(0, 0, c.width, c.height);
    gl.clearColor(0.933, 0.945, 0.961, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!this.mesh) return;
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(this.prog);
    const m = this.mesh, s = 1 / m.radius;
    let mv = translate(-m.centre[0], -m.centre[1], -m.centre[2]);
    mv = mul(scale(s), mv);
    mv = mul(rotY(this.yaw), mv);
    mv = mul(rotX(this.pitch), mv);
    mv = mul(translate(0, 0, -this.dist), mv);
    gl.uniformMatrix4fv(this.loc.mv, false, mv);
    gl.uniformMatrix4fv(this.loc.pr, false, perspective(0.8, c.width / Math.max(1, c.height), 0.05, 100));
    gl.bindBuffer(gl.ARRAY_BUFFER, m.pb); gl.enableVertexAttribArray(this.loc.p); gl.vertexAttribPointer(this.loc.p, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, m.nb); gl.enableVertexAttribArray(this.loc.n); gl.vertexAttribPointer(this.loc.n, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, m.ib);
    gl.drawElements(gl.TRIANGLES, m.count, m.type, 0);
  };

  window.HeatseekViewer = Viewer;
})();
