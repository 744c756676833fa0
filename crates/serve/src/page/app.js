// The search page: drop or choose a mesh → preview in the viewer and POST /api/query;
// results as a grid of thumbnails (rank, class, distance); click a hit to view it;
// browse the library by class. Every request's error is shown, not swallowed.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const viewer = new window.HeatseekViewer($("viewer"));
  let busy = false;

  function showError(msg) {
    const e = $("error");
    e.textContent = msg; e.hidden = !msg;
  }
  function caption(text) { $("viewer-caption").textContent = text; }

  async function errorText(res) {
    try { const j = await res.json(); return j.error || JSON.stringify(j); }
    catch (_) { return res.status + " " + res.statusText; }
  }

  async function viewShape(id, label) {
    try {
      const res = await fetch("/api/shapes/" + id + "/mesh");
      if (!res.ok) throw new Error(await errorText(res));
      const m = viewer.show(await res.arrayBuffer());
      caption(label + " (" + m.vertices + " vertices, " + m.faces + " faces)");
    } catch (e) { showError("cannot show shape " + id + ": " + e.message); }
  }

  function card(s, extra) {
    const li = document.createElement("li");
    const b = document.createElement("button");
    b.type = "button";
    b.dataset.shapeId = s.shape_id !== undefined ? s.shape_id : s.id;
    b.dataset.cls = s.class;
    const img = document.createElement("img");
    img.src = "/api/shapes/" + b.dataset.shapeId + "/thumbnail.png";
    img.alt = s.class + ": " + s.path;
    img.loading = "lazy";
    b.appendChild(img);
    for (const [cls, text] of extra) {
      const d = document.createElement("div"); d.className = cls; d.textContent = text; b.appendChild(d);
    }
    b.setAttribute("aria-label", extra.map((x) => x[1]).join(", "));
    b.addEventListener("click", () => {
      document.querySelectorAll(".grid button[aria-current]").forEach((x) => x.removeAttribute("aria-current"));
      b.setAttribute("aria-current", "true");
      viewShape(b.dataset.shapeId, s.class + " — " + s.path);
    });
    li.appendChild(b);
    return li;
  }

  function progress(text) {
    $("progress").hidden = !text;
    $("progress-text").textContent = text || "";
  }

  // POST a file with upload progress (XMLHttpRequest reports it; fetch does not).
  function post(url, file, onUpload) {
    return new Promise((resolve, reject) => {
      const xhr = new XMLHttpRequest();
      xhr.open("POST", url);
      xhr.responseType = url.indexOf("/api/preview") === 0 ? "arraybuffer" : "text";
      xhr.upload.onprogress = (e) => { if (onUpload && e.lengthComputable) onUpload(e.loaded / e.total); };
      xhr.onload = () => resolve(xhr);
      xhr.onerror = () => reject(new Error("the server did not answer (is it running?)"));
      const fd = new FormData();
      fd.append("mesh", file, file.name);
      xhr.send(fd);
    });
  }

  function xhrError(xhr) {
    let text = xhr.response;
    if (text instanceof ArrayBuffer) text = new TextDecoder().decode(text);
    try { const j = JSON.parse(text); return j.error || text; } catch (_) { return xhr.status + " " + xhr.statusText; }
  }

  async function runQuery(file) {
    if (busy) return;
    busy = true;
    showError("");
    $("notes").textContent = "";
    $("results").replaceChildren();
    $("results").removeAttribute("data-state");
    const k = $("k").value;
    const t0 = performance.now();
    let phase = "uploading " + file.name;
    progress(phase + "…");
    const timer = setInterval(() => progress(phase + "… " + ((performance.now() - t0) / 1000).toFixed(1) + " s"), 200);
    // Preview and query in parallel; the preview's failure does not stop the query.
    post("/api/preview", file).then((xhr) => {
      if (xhr.status === 200) {
        const m = viewer.show(xhr.response);
        caption("query: " + file.name + " (" + m.vertices + " vertices, " + m.faces + " faces)");
      } else {
        caption("query: " + file.name + " (cannot be shown: " + xhrError(xhr) + ")");
      }
    }).catch((e) => caption("query: " + file.name + " (cannot be shown: " + e.message + ")"));
    try {
      const xhr = await post("/api/query?k=" + encodeURIComponent(k), file, (f) => {
        phase = f < 1 ? "uploading " + file.name + " " + Math.round(f * 100) + "%" : "computing the descriptor and searching";
      });
      if (xhr.status !== 200) throw new Error(xhrError(xhr));
      const r = JSON.parse(xhr.responseText);
      const ol = $("results");
      for (const h of r.hits) {
        ol.appendChild(card(h, [["rank", "#" + h.rank], ["cls", h.class], ["dist", "distance " + h.distance.toFixed(4)], ["path", h.path]]));
      }
      ol.dataset.state = "done";
      const t = r.timings;
      const notes = [r.hits.length + " hits in " + t.total_s.toFixed(2) + " s (spectrum " + t.spectrum_s.toFixed(2) + " s, search " + (t.search_s * 1000).toFixed(1) + " ms)"]
        .concat(r.notes.map((n) => "note: " + n), r.warnings.map((w) => "warning: " + w));
      for (const n of notes) { const p = document.createElement("p"); p.textContent = n; $("notes").appendChild(p); }
    } catch (e) {
      $("results").dataset.state = "error";
      // Readers' messages already name the file.
      showError(e.message.startsWith(file.name) ? e.message : file.name + ": " + e.message);
    } finally {
      clearInterval(timer);
      progress("");
      busy = false;
    }
  }

  const input = $("file"), drop = $("drop");
  input.addEventListener("change", () => { if (input.files.length) runQuery(input.files[0]); input.value = ""; });
  ["dragenter", "dragover"].forEach((t) => drop.addEventListener(t, (e) => { e.preventDefault(); drop.classList.add("over"); }));
  ["dragleave", "drop"].forEach((t) => drop.addEventListener(t, () => drop.classList.remove("over")));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    if (e.dataTransfer.files.length) runQuery(e.dataTransfer.files[0]);
  });
  // Dropping anywhere on the page counts, instead of the browser opening the file.
  document.addEventListener("dragover", (e) => e.preventDefault());
  document.addEventListener("drop", (e) => { e.preventDefault(); if (e.target !== drop && e.dataTransfer.files.length) runQuery(e.dataTransfer.files[0]); });

  // Browse.
  let page = 1;
  async function browse() {
    const cls = $("class").value;
    try {
      const res = await fetch("/api/shapes?page=" + page + (cls ? "&class=" + encodeURIComponent(cls) : ""));
      if (!res.ok) throw new Error(await errorText(res));
      const j = await res.json();
      const ul = $("shapes");
      ul.replaceChildren(...j.shapes.map((s) => card(s, [["cls", s.class], ["path", s.path], ["dist", s.vertices + " vertices"]])));
      $("browse-count").textContent = j.total + " shape(s)";
      $("page-label").textContent = "page " + j.page + " of " + Math.max(1, j.pages);
      $("prev").disabled = j.page <= 1;
      $("next").disabled = j.page >= j.pages;
    } catch (e) { showError("cannot list the library: " + e.message); }
  }
  $("class").addEventListener("change", () => { page = 1; browse(); });
  $("prev").addEventListener("click", () => { page = Math.max(1, page - 1); browse(); });
  $("next").addEventListener("click", () => { page += 1; browse(); });

  function tab(which) {
    const search = which === "search";
    $("search").hidden = !search; $("browse").hidden = search;
    $("tab-search").setAttribute("aria-pressed", String(search));
    $("tab-browse").setAttribute("aria-pressed", String(!search));
    if (!search) browse();
  }
  $("tab-search").addEventListener("click", () => tab("search"));
  $("tab-browse").addEventListener("click", () => tab("browse"));

  fetch("/api/library").then(async (res) => {
    if (!res.ok) throw new Error(await errorText(res));
    const lib = await res.json();
    const classes = Object.keys(lib.classes);
    $("library-summary").textContent = lib.library + ": " + lib.shapes + " shapes in " + classes.length + " classes";
    for (const c of classes) {
      const o = document.createElement("option"); o.value = c; o.textContent = c + " (" + lib.classes[c] + ")"; $("class").appendChild(o);
    }
  }).catch((e) => showError("cannot read the library: " + e.message));
})();
