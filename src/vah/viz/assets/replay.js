
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("vah-data").textContent);
  const TR = DATA.traces, COLORS = DATA.colors, RC = DATA.role_colors, RA = DATA.role_abbrev, RM = DATA.role_meaning || {};
  const HALO = "#e7298a", CARRY = "#f2c14e";
  const C = 16, NS = "http://www.w3.org/2000/svg";
  const nSteps = Math.max.apply(null, TR.map(function (tr) { return tr.steps.length; }));
  const color = function (i) { return COLORS[i % COLORS.length]; };
  const key = function (c) { return c[0] + "," + c[1]; };
  const EVENT_NAMES = { E0: "incidental scan", E1: "verify watch resolved", E2: "robot drop-off", E3: "close" };
  let cur = 0, timer = null;

  function svg(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function h(tag, attrs, parent, text) {
    const e = document.createElement(tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v) { return (v === null || v === undefined) ? "-" : (typeof v === "number" && !Number.isInteger(v) ? v.toFixed(2) : String(v)); }
  function same(a, b) { return a[0] === b[0] && a[1] === b[1]; }

  // Everything that does not depend on the step is computed once per trace.
  function prepare(tr) {
    const n = tr.robots.length, steps = tr.steps;
    const t0 = (tr.t_H === null || tr.t_H === undefined) ? 0 : tr.t_H;
    const soc = [0];
    for (let k = 1; k < steps.length; k++) {
      let m = 0;
      if (k > t0) for (let i = 0; i < n; i++) if (!same(steps[k - 1].positions[i], steps[k].positions[i])) m++;
      soc.push(soc[k - 1] + m);
    }
    const plans = [];
    for (let i = 0; i < n; i++) plans.push([]);
    steps.forEach(function (s, k) {
      if (!s.plans) return;
      for (const rid in s.plans) { const i = Number(rid); if (i >= 0 && i < n) plans[i].push([k, s.plans[rid]]); }
    });
    const cluster = {};
    for (const q of tr.clusters || []) for (const c of q.cells || []) cluster[key(c)] = q;
    for (const inj of tr.injections || []) for (const q of inj.clusters || []) for (const c of q.cells || []) cluster[key(c)] = q;
    // every claimed cell with the step it was claimed at (later claims of repeated claims) and its truth
    const claimAt = [], realSet = new Set();
    const inj = tr.injections || [];
    if (inj.length > 1) {
      for (const i of inj) { for (const c of i.cells || []) claimAt.push([c, i.t]); for (const c of i.real || []) realSet.add(key(c)); }
    } else {
      for (const c of tr.claim || []) claimAt.push([c, tr.t_H]);
      for (const c of tr.real || []) realSet.add(key(c));
    }
    return { n: n, t0: t0, soc: soc, plans: plans, claim: tr.claim || [], claimAt: claimAt, real: realSet,
             calls: tr.verifier_calls || [], cluster: cluster };
  }

  function planAt(P, i, t) {
    let best = null;
    for (const c of P.plans[i]) { if (c[0] <= t) best = c; else break; }
    if (!best) return null;
    const rest = best[1].slice(t - best[0]);
    return rest.length ? rest : best[1].slice(-1);
  }

  function describe(ev, P) {
    const rs = Array.isArray(ev.robots) ? " robots [" + ev.robots.join(", ") + "]" : "";
    switch (ev.type) {
      case "claim": {
        const cells = Array.isArray(ev.cells) ? ev.cells.length : ev.cells;
        const cl = Array.isArray(ev.clusters) ? ev.clusters.length : ev.clusters;
        return ["claim injected: " + fmt(cells) + " cells in " + fmt(cl) + " cluster(s)", null];
      }
      case "delivered": return ["robot " + ev.robot + " delivered", null];
      case "guard_wait": return ["guard wait: robot " + ev.robot + (ev.reason ? " (" + ev.reason + ")" : ""), null];
      case "verify": {
        const call = (typeof ev.call === "number") ? P.calls[ev.call] : null;
        return ["V call #" + fmt(ev.call) + (ev.event ? " on " + ev.event : "") + rs, call ? callText(call) : null];
      }
      default: {
        if (/^E[0-3]$/.test(ev.type)) return [ev.type + " (" + EVENT_NAMES[ev.type] + "):" + rs, null];
        const rest = Object.assign({}, ev); delete rest.type; delete rest.t;
        return [ev.type + " " + JSON.stringify(rest), null];
      }
    }
  }
  // V's answer in words: one "r<i> Role -> (x, y)" per assignment, then its notes.
  function answerText(ans) {
    if (ans === null || ans === undefined) return "none";
    const list = Array.isArray(ans) ? ans : (Array.isArray(ans.assignments) ? ans.assignments : null);
    if (!list) return JSON.stringify(ans);
    let s = list.map(function (a) {
      if (!a || typeof a !== "object") return JSON.stringify(a);
      let t = "r" + fmt(a.robot) + " " + fmt(a.role);
      if (Array.isArray(a.standoff)) t += " \u2192 (" + a.standoff.join(", ") + ")";
      return t;
    }).join(", ");
    if (ans.notes && ans.notes.length) s += "; notes: " + ans.notes.join("; ");
    return s;
  }
  function callText(call) {
    let s = "answer: " + answerText(call.answer);
    if (s.length > 600) s = s.slice(0, 600) + " ...";
    s += "  | valid: " + fmt(call.valid);
    if (call.attempts !== undefined && call.attempts !== null) s += ", attempts: " + fmt(call.attempts);
    if (Array.isArray(call.llm_attempts)) s += ", LLM answers: " + call.llm_attempts.length + " (" +
      call.llm_attempts.filter(function (a) { return a && a.valid === true; }).length + " valid)";
    if (call.fallback) s += ", FALLBACK" + (call.answered_by ? " to " + fmt(call.answered_by) : "") + ": " +
      (call.fallback_why ? String(call.fallback_why).slice(0, 300) : (typeof call.fallback === "string" ? call.fallback : JSON.stringify(call.fallback)));
    if (call.violations && call.violations.length) s += ", violations: " + JSON.stringify(call.violations).slice(0, 300);
    if (call.module) s = "V = " + call.module + "; " + s;
    return s;
  }
  function buildPanel(tr, k) {
    const P = prepare(tr), W = tr.width, H = tr.height;
    const sec = h("section", { "class": "panel", "data-trace": k }, document.getElementById("panels"));
    const h2 = h("h2", {}, sec, tr.name + " ");
    h("small", {}, h2, [tr.category, "seed " + fmt(tr.seed), "t_H = " + fmt(tr.t_H), "status " + fmt(tr.status)].join(" \u00b7 ")
      + (tr.error ? " (" + tr.error + ")" : ""));
    const m = tr.metrics || {};
    h("div", { "class": "final" }, sec, "final: SOC " + fmt(m.soc) + ", SOC(T_V) " + fmt(m.soc_tv) + ", makespan " + fmt(m.makespan) +
      ", coverage " + fmt(m.coverage) + ", T_M " + fmt(m.T_M) + ", T_V " + fmt(m.T_V) + ", D_m " + fmt(m.excess));
    const root = svg("svg", { "class": "grid", viewBox: "0 0 " + W * C + " " + H * C, "data-trace": k,
      width: W * C, height: H * C }, sec);
    svg("rect", { x: 0, y: 0, width: W * C, height: H * C, fill: "#fff" }, root);
    // One path per kind keeps the static layer to a handful of DOM nodes.
    let walls = "", shelves = "";
    for (const c of tr.blocked || []) {
      const d = "M" + c[0] * C + " " + c[1] * C + "h" + C + "v" + C + "h-" + C + "z";
      if (c[0] === 0 || c[1] === 0 || c[0] === W - 1 || c[1] === H - 1) walls += d; else shelves += d;
    }
    svg("path", { d: walls || "M0 0", fill: "#3a3a3a" }, root);
    svg("path", { d: shelves || "M0 0", fill: "#8d8d8d" }, root);
    const own = {};
    tr.robots.forEach(function (r, i) { own[key(r.dropoff)] = i; });
    for (const c of tr.dropoffs || []) {
      if (key(c) in own) continue;
      svg("rect", { x: c[0] * C + 1, y: c[1] * C + 1, width: C - 2, height: C - 2, fill: "none", stroke: "#b0b0b0" }, root);
    }
    tr.robots.forEach(function (r, i) {
      svg("rect", { "class": "dropoff", "data-robot": i, x: r.dropoff[0] * C + 1, y: r.dropoff[1] * C + 1,
        width: C - 2, height: C - 2, fill: color(i), "fill-opacity": 0.45 }, root);
    });
    (tr.pickups || []).forEach(function (c, s) {
      svg("rect", { "class": "pickup", x: c[0] * C, y: c[1] * C, width: C, height: C, fill: "#f2c14e", stroke: "#8a6d1d" }, root);
      const t = svg("text", { x: c[0] * C + C / 2, y: c[1] * C - 3, "font-size": 11, "font-weight": "bold",
        "text-anchor": "middle" }, root);
      t.textContent = "S" + s;
    });
    const layers = {};
    for (const name of ["claim", "sense", "overlay", "paths", "stand", "robots"]) layers[name] = svg("g", { "class": "layer-" + name }, root);
    layers.overlay.style.display = "none";  // off until the "nominal vs actual" box is ticked
    const nominal = (tr.derived || {}).nominal;
    const actual = [];
    for (let i = 0; i < P.n; i++) {
      if (nominal && nominal[i]) svg("polyline", { "class": "nominal", "data-robot": i, fill: "none", stroke: color(i),
        "stroke-width": 1.5, "stroke-dasharray": "5 4", points: nominal[i].map(function (c) { return (c[0] * C + C / 2) + "," + (c[1] * C + C / 2); }).join(" ") }, layers.overlay);
      actual.push(svg("polyline", { "class": "actual", "data-robot": i, fill: "none", stroke: color(i), "stroke-width": 4,
        "stroke-opacity": 0.45, "stroke-linejoin": "round", "stroke-linecap": "round" }, layers.overlay));
    }
    const robots = [];
    for (let i = 0; i < P.n; i++) {
      const g = svg("g", { "class": "robot", "data-trace": k, "data-robot": i }, layers.robots);
      const halo = svg("circle", { "class": "halo", r: C * 0.62, fill: "none", stroke: HALO, "stroke-width": 2,
        "stroke-dasharray": "3 2", display: "none" }, g);
      const circ = svg("circle", { r: C * 0.42, fill: color(i), stroke: "#000", "stroke-width": 1 }, g);
      const letter = svg("text", { "class": "rid", y: 3.5, "font-size": i < 10 ? 9 : 7, "font-weight": "bold", "text-anchor": "middle", fill: "#fff" }, g);
      letter.textContent = String(i);
      const carry = svg("circle", { "class": "carry", cx: -C * 0.3, cy: C * 0.3, r: C * 0.17, fill: CARRY, stroke: "#000",
        "stroke-width": 0.6, display: "none" }, g);
      const role = svg("text", { "class": "role", x: C * 0.45, y: -C * 0.45, "font-size": 10, "font-weight": "bold" }, g);
      svg("title", {}, g).textContent = "robot " + i;
      robots.push({ g: g, circ: circ, letter: letter, role: role, title: g.lastChild, halo: halo, carry: carry });
    }
    const cnt = h("div", { "class": "counters" }, sec);
    const counters = {};
    for (const [name, label] of [["t", "t"], ["soc", "SOC"], ["coverage", "coverage"], ["unresolved", "unresolved"],
      ["delivered", "delivered"], ["changed", "routes changed"], ["roles", "roles"]]) {
      const span = h("span", {}, cnt, label + " ");
      counters[name] = h("b", { "data-counter": name, "data-trace": k }, span, "-");
    }
    const fin = h("span", { "class": "finished" }, cnt, "");
    const strip = buildStrip(sec, tr, k);
    // The event log: every step event, plus V's calls no verify event points at.
    const log = h("ol", { "class": "log", "data-trace": k }, sec);
    const items = [], used = {};
    tr.steps.forEach(function (s) {
      for (const ev of s.events || []) {
        const t = (typeof ev.t === "number") ? ev.t : s.t;
        if (ev.type === "verify" && typeof ev.call === "number") used[ev.call] = true;
        items.push([t, describe(ev, P), ev.type]);
      }
    });
    P.calls.forEach(function (call, c) {
      if (!used[c]) items.push([typeof call.t === "number" ? call.t : 0, ["V call #" + c + (call.event ? " on " + call.event : "") +
        (Array.isArray(call.robots) ? " robots [" + call.robots.join(", ") + "]" : ""), callText(call)], "verify"]);
    });
    const D = tr.derived || {};
    for (const rc of D.routes || []) {
      const t = rc[0], rs = rc[1];
      const what = rs.length + " route" + (rs.length === 1 ? "" : "s") + " changed" + (t === tr.t_H ? " at t_H" : "");
      items.push([t, [what + ": robots [" + rs.join(", ") + "]", null], "route"]);
    }
    for (const v of D.verified || []) {
      items.push([v[0], ["cluster " + v[1] + " verified (I(q) = " + v[2] + ", " + v[3] + " cell" + (v[3] === 1 ? "" : "s") +
        "): fully observed", null], "verified"]);
    }
    // stable: at one step the claim comes first, then routes, then the rest
    const rank = function (ty) { return ty === "claim" ? 0 : (ty === "route" ? 1 : 2); };
    items.sort(function (a, b) { return (a[0] - b[0]) || (rank(a[2]) - rank(b[2])); });
    const lis = items.map(function (it) {
      const li = h("li", { "data-t": it[0], "data-type": it[2] }, log);
      h("span", { "class": "lt" }, li, "t=" + it[0]);
      li.appendChild(document.createTextNode(it[1][0]));
      if (it[1][1]) h("span", { "class": "ans" }, li, it[1][1]);
      li.addEventListener("click", function () { stop(); setStep(it[0]); });
      return li;
    });
    if (!lis.length) h("li", { "class": "future" }, log, "no events");
    return { tr: tr, P: P, layers: layers, robots: robots, counters: counters, fin: fin, log: log, lis: lis,
      actual: actual, strip: strip };
  }

  // The time-series strip: one row per series, its own scale, t_H and the current step as lines.
  function buildStrip(sec, tr, k) {
    const S = (tr.derived || {}).series || {}, T = tr.steps.length;
    const Wd = 600, rowH = 34, left = 150, right = 54, top = 4;
    const rows = [["excess", "excess moves", function (v) { return String(v); }],
      ["unresolved", "unresolved claimed cells", function (v) { return String(v); }],
      ["coverage", "coverage", function (v) { return (100 * v).toFixed(0) + "%"; }]];
    const root = svg("svg", { "class": "strip", "data-trace": k, viewBox: "0 0 " + Wd + " " + (rows.length * rowH + top * 2) }, sec);
    const x = function (t) { return left + (T > 1 ? t / (T - 1) : 0) * (Wd - left - right); };
    const th = tr.t_H;
    const out = { x: x, values: {}, labels: {} };
    rows.forEach(function (row, r) {
      const name = row[0], vals = S[name] || [], y0 = top + r * rowH;
      const nums = vals.filter(function (v) { return v !== null && v !== undefined; });
      const lo = Math.min(0, Math.min.apply(null, nums.length ? nums : [0])), hi = Math.max.apply(null, nums.length ? nums : [1]);
      const span = (hi - lo) || 1;
      const y = function (v) { return y0 + rowH - 6 - (v - lo) / span * (rowH - 12); };
      svg("rect", { x: left, y: y0 + 2, width: Wd - left - right, height: rowH - 4, fill: "#fff", stroke: "#ddd" }, root);
      svg("text", { x: 4, y: y0 + rowH / 2 + 4, "font-size": 11 }, root).textContent = row[1];
      svg("text", { x: left - 4, y: y0 + 11, "font-size": 8, "text-anchor": "end", fill: "#777" }, root).textContent = row[2](hi);
      svg("text", { x: left - 4, y: y0 + rowH - 4, "font-size": 8, "text-anchor": "end", fill: "#777" }, root).textContent = row[2](lo);
      let pts = "";
      vals.forEach(function (v, t) { if (v !== null && v !== undefined) pts += x(t) + "," + y(v) + " "; });
      svg("polyline", { "class": "series", "data-series": name, points: pts.trim(), fill: "none",
        stroke: name === "excess" ? HALO : (name === "unresolved" ? "#d62728" : "#1f77b4"), "stroke-width": 1.5 }, root);
      const lab = svg("text", { "class": "now", "data-series": name, "data-trace": k, x: Wd - right + 4, y: y0 + rowH / 2 + 4,
        "font-size": 11, "font-weight": "bold" }, root);
      out.values[name] = vals;
      out.labels[name] = [lab, row[2]];
    });
    if (th !== null && th !== undefined) svg("line", { x1: x(th), x2: x(th), y1: top, y2: top + rows.length * rowH, stroke: "#999",
      "stroke-dasharray": "2 2" }, root);
    if (!nums_ok(S.excess)) svg("text", { x: left + 6, y: top + 20, "font-size": 10, fill: "#a33" }, root).textContent =
      "no nominal plans in this trace (recorded without plans): no excess series";
    out.cursor = svg("line", { "class": "cursor", y1: top, y2: top + rows.length * rowH, stroke: "#000" }, root);
    return out;
  }
  function nums_ok(vals) { return Array.isArray(vals) && vals.some(function (v) { return v !== null && v !== undefined; }); }

  function drawPanel(p, t) {
    const tr = p.tr, P = p.P, last = tr.steps.length - 1, tt = Math.min(t, last), s = tr.steps[tt];
    const n = P.n, L = p.layers;
    const delivered = s.delivered || [], carrying = s.carrying || [], roles = s.roles || null;
    // Claimed cells: nothing before t_H; afterwards resolved = not in X_t any more.
    L.claim.replaceChildren();
    if (tr.t_H !== null && tr.t_H !== undefined && tt >= tr.t_H) {
      const left = new Set((s.unresolved || []).map(key));
      for (const ca of P.claimAt) {
        const c = ca[0];
        if (ca[1] > tt) continue;
        const un = left.has(key(c)), real = P.real.has(key(c));
        const g = svg("g", { "class": un ? "claim unresolved" : "claim resolved", "data-x": c[0], "data-y": c[1],
          opacity: un ? 1 : 0.22 }, L.claim);
        const x = c[0] * C, y = c[1] * C, q = P.cluster[key(c)];
        svg("title", {}, g).textContent = "claimed (" + c[0] + ", " + c[1] + ")" +
          (q ? ", cluster " + q.id + ", I(q) = " + q.impact : "") + (un ? ", unresolved" : ", resolved") +
          (real ? ", a real obstacle" : "");
        svg("rect", { x: x, y: y, width: C, height: C, fill: "#f7b6b6" }, g);
        svg("path", { d: "M" + (x + 3) + " " + (y + 3) + "L" + (x + C - 3) + " " + (y + C - 3) + "M" + (x + C - 3) + " " + (y + 3) +
          "L" + (x + 3) + " " + (y + C - 3), stroke: "#d62728", "stroke-width": 2 }, g);
        if (real) {  // a real obstacle: a dark square, drawn whether observed or not
          g.setAttribute("opacity", 1);
          g.setAttribute("class", g.getAttribute("class") + " real");
          svg("rect", { x: x + 2, y: y + 2, width: C - 4, height: C - 4, fill: "#4a2511", stroke: "#ff7f0e", "stroke-width": 1.5 }, g);
        }
      }
    }
    L.sense.replaceChildren();
    const rho = tr.rho || 0;
    if (rho > 0) s.positions.forEach(function (c, i) {
      if (delivered[i]) return;
      svg("rect", { x: (c[0] - rho) * C, y: (c[1] - rho) * C, width: (2 * rho + 1) * C, height: (2 * rho + 1) * C,
        fill: "none", stroke: color(i), "stroke-dasharray": "3 3", "stroke-opacity": 0.7 }, L.sense);
    });
    L.paths.replaceChildren();
    for (let i = 0; i < n; i++) {
      if (delivered[i]) continue;
      const path = planAt(P, i, tt);
      if (!path || path.length < 2) continue;
      svg("polyline", { "class": "plan", "data-robot": i, points: path.map(function (c) { return (c[0] * C + C / 2) + "," + (c[1] * C + C / 2); }).join(" "),
        fill: "none", stroke: color(i), "stroke-width": 2, "stroke-opacity": 0.7, "stroke-linejoin": "round" }, L.paths);
    }
    L.stand.replaceChildren();
    (s.standoffs || []).forEach(function (c, i) {
      if (!c) return;
      const x = c[0] * C + C / 2, y = c[1] * C + C / 2, r = C * 0.4;
      svg("path", { "class": "standoff", "data-robot": i, d: "M" + x + " " + (y - r) + "L" + (x + r) + " " + y + "L" + x + " " + (y + r) + "L" + (x - r) + " " + y + "Z",
        fill: "none", stroke: color(i), "stroke-width": 2 }, L.stand);
    });
    // overlay: the cells visited up to now
    p.actual.forEach(function (pl, i) {
      let pts = "";
      for (let k2 = 0; k2 <= tt; k2++) { const c = tr.steps[k2].positions[i]; pts += (c[0] * C + C / 2) + "," + (c[1] * C + C / 2) + " "; }
      pl.setAttribute("points", pts.trim());
    });
    const from = (tr.derived || {}).changed_from || [];
    let nChanged = 0;
    const roleCount = {};
    p.robots.forEach(function (R, i) {
      const c = s.positions[i], role = roles ? roles[i] : null;
      R.g.setAttribute("transform", "translate(" + (c[0] * C + C / 2) + "," + (c[1] * C + C / 2) + ")");
      R.g.setAttribute("data-x", c[0]);
      R.g.setAttribute("data-y", c[1]);
      R.g.setAttribute("data-carrying", carrying[i] ? "1" : "0");
      R.g.setAttribute("data-role", role || "");
      R.carry.setAttribute("display", (carrying[i] && !delivered[i]) ? "inline" : "none");
      const ch = from[i] !== null && from[i] !== undefined && tt >= from[i];
      R.halo.setAttribute("display", ch ? "inline" : "none");
      R.g.setAttribute("data-changed", ch ? "1" : "0");
      if (ch) nChanged++;
      R.circ.setAttribute("stroke", role ? (RC[role] || "#000") : "#000");
      R.circ.setAttribute("stroke-width", role ? 2.5 : 1);
      R.role.textContent = role ? (RA[role] || role.charAt(0)) : "";
      R.role.setAttribute("fill", role ? (RC[role] || "#000") : "#000");
      R.title.textContent = "robot " + i + " at (" + c[0] + ", " + c[1] + ")" + (role ? " " + role : "") + (carrying[i] && !delivered[i] ? " carrying" : "") +
        (ch ? " route changed at t = " + from[i] : "") + (delivered[i] ? " delivered" : "");
      if (role) roleCount[role] = (roleCount[role] || 0) + 1;
    });
    const K = p.counters;
    K.t.textContent = String(tt);
    K.soc.textContent = String(P.soc[tt]);
    const past = tr.t_H !== null && tr.t_H !== undefined && tt >= tr.t_H;
    const claimedNow = P.claimAt.filter(function (ca) { return ca[1] <= tt; }).length;
    K.coverage.textContent = (past && claimedNow) ? ((claimedNow - (s.unresolved || []).length) / claimedNow).toFixed(2) : "-";
    K.unresolved.textContent = String((s.unresolved || []).length);
    K.delivered.textContent = delivered.filter(Boolean).length + "/" + n;
    K.roles.textContent = roles ? Object.keys(roleCount).sort().map(function (r) { return r + " " + roleCount[r]; }).join(", ") : "-";
    p.fin.textContent = t > last ? "finished at t = " + last : "";
    K.changed.textContent = String(nChanged);
    const st = p.strip;
    st.cursor.setAttribute("x1", st.x(tt));
    st.cursor.setAttribute("x2", st.x(tt));
    for (const name in st.labels) {
      const v = st.values[name][tt], lab = st.labels[name];
      lab[0].textContent = (v === null || v === undefined) ? "-" : lab[1](v);
      lab[0].setAttribute("data-value", (v === null || v === undefined) ? "" : String(v));
    }
    let now = null;
    for (const li of p.lis) {
      const lt = Number(li.getAttribute("data-t"));
      li.className = lt < tt ? "past" : (lt === tt ? "now" : "future");
      if (lt <= tt) now = li;
    }
    // Scroll the log box only (scrollIntoView would scroll the whole page).
    if (now) p.log.scrollTop = Math.max(0, now.offsetTop - p.log.offsetTop - p.log.clientHeight + now.offsetHeight + 4);
    else p.log.scrollTop = 0;
  }

  const panels = TR.map(buildPanel);
  const slider = document.getElementById("slider"), tlabel = document.getElementById("tlabel");
  const playBtn = document.getElementById("play"), speed = document.getElementById("speed");
  slider.max = String(nSteps - 1);
  const notes = document.getElementById("notes");
  for (const note of DATA.notes) h("div", {}, notes, "note: " + note);
  // the real-obstacle glyph is listed only when some trace has real cells (partly true claims)
  if (!panels.some(function (p) { return p.P.real.size > 0; })) {
    for (const li of document.querySelectorAll("#legend .legend-real")) li.remove();
  }
  const legendRoles = document.getElementById("legend-roles");
  for (const r in RA) {
    const b = h("b", { style: "color:" + RC[r], "data-role": r }, legendRoles, RA[r] + " = " + (RM[r] || r));
    b.title = r;
  }

  function setStep(t) {
    t = Math.max(0, Math.min(nSteps - 1, Math.round(Number(t)) || 0));
    cur = t;
    slider.value = String(t);
    const th = TR[0].t_H;
    tlabel.textContent = "t = " + t + " / " + (nSteps - 1) + ((th !== null && th !== undefined) ? "  (t_H = " + th + ")" : "");
    panels.forEach(function (p) { drawPanel(p, t); });
    document.body.setAttribute("data-step", String(t));
  }
  function stop() { if (timer !== null) { clearInterval(timer); timer = null; } playBtn.innerHTML = "&#9654; play"; }
  function play() {
    if (timer !== null) return;
    if (cur >= nSteps - 1) setStep(0);
    playBtn.innerHTML = "&#10074;&#10074; pause";
    timer = setInterval(function () { if (cur >= nSteps - 1) stop(); else setStep(cur + 1); }, Number(speed.value));
  }
  function toggle() { if (timer === null) play(); else stop(); }

  slider.addEventListener("input", function () { stop(); setStep(slider.value); });
  slider.addEventListener("change", function () { setStep(slider.value); });
  playBtn.addEventListener("click", toggle);
  document.getElementById("prev").addEventListener("click", function () { stop(); setStep(cur - 1); });
  document.getElementById("next").addEventListener("click", function () { stop(); setStep(cur + 1); });
  document.getElementById("jump-th").addEventListener("click", function () { stop(); const th = TR[0].t_H; setStep(th === null ? 0 : th); });
  speed.addEventListener("change", function () { if (timer !== null) { stop(); play(); } });
  document.querySelectorAll("input[data-layer]").forEach(function (cb) {
    cb.addEventListener("change", function () {
      const name = cb.getAttribute("data-layer");
      panels.forEach(function (p) { p.layers[name === "roles" ? "stand" : name].style.display = cb.checked ? "" : "none"; });
      if (name === "overlay") document.body.setAttribute("data-overlay", cb.checked ? "1" : "0");
      if (name === "roles") document.querySelectorAll(".robot .role").forEach(function (e) { e.style.display = cb.checked ? "" : "none"; });
    });
  });
  document.addEventListener("keydown", function (e) {
    if (e.target === slider && (e.key === "ArrowLeft" || e.key === "ArrowRight") && !e.shiftKey) return; // the slider steps itself
    if (e.target && e.target.tagName === "SELECT") return;
    const big = e.shiftKey ? 10 : 1;
    if (e.key === "ArrowRight") { stop(); setStep(cur + big); }
    else if (e.key === "ArrowLeft") { stop(); setStep(cur - big); }
    else if (e.key === " ") { toggle(); }
    else if (e.key === "Home") { stop(); setStep(0); }
    else if (e.key === "End") { stop(); setStep(nSteps - 1); }
    else return;
    e.preventDefault();
  });
  window.vahReplay = { setStep: setStep, step: function () { return cur; }, nSteps: nSteps, play: play, stop: stop };
  setStep(0);
})();
