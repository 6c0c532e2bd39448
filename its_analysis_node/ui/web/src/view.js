// The experiments side by side in three.js: each experiment's mesh coloured by the histogram
// segment of every vertex, its control points, pins, drag spring, force arrows, wireframe and
// the colliders; orbit, pan and zoom. Picking follows the thesis (4.2.1): the ray through the
// pointer is tested against every control point (a sphere of a fixed radius) of every
// experiment, and the nearest one hit is taken.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const PIN_COLOR = 0x285aff;
const DRAG_COLOR = 0xff2828;
const POINT_COLOR = 0x28c83c;
const COLLIDER_COLOR = 0x969696;
const MESH_COLOR = new THREE.Color(0.69, 0.88, 0.9); // powder blue until a histogram arrives

/** The hue ramp of the thesis's Fig. 1: blue (weak) to red (strong), as RGB in [0, 1]. */
export function segmentColors(count) {
  const colors = [];
  for (let k = 0; k < count; k++) {
    const hue = count > 1 ? (240 - (240 * k) / (count - 1)) / 360 : 240 / 360;
    colors.push(new THREE.Color().setHSL(hue, 1.0, 0.5));
  }
  return colors;
}

function rendererName(canvas) {
  const probe = document.createElement("canvas").getContext("webgl2");
  const info = probe && probe.getExtension("WEBGL_debug_renderer_info");
  return info ? String(probe.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
}

class Experiment {
  constructor(name, index, offset, topology, scene) {
    this.name = name;
    this.index = index;
    this.offset = offset;
    const n = topology.vertexCount;
    this.vertexCount = n;
    this.positions = new Float32Array(topology.rest);
    this.group = new THREE.Group();
    this.group.position.copy(offset);
    scene.add(this.group);

    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(this.positions, 3));
    const colors = new Float32Array(3 * n);
    for (let i = 0; i < n; i++) MESH_COLOR.toArray(colors, 3 * i);
    geometry.setAttribute("color", new THREE.BufferAttribute(colors, 3));
    geometry.setIndex(new THREE.BufferAttribute(topology.triangles, 1));
    geometry.computeVertexNormals();
    this.geometry = geometry;
    this.mesh = new THREE.Mesh(
      geometry,
      new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide })
    );
    this.group.add(this.mesh);

    const wire = new THREE.BufferGeometry();
    wire.setAttribute("position", geometry.getAttribute("position"));
    wire.setIndex(new THREE.BufferAttribute(topology.edges, 1));
    this.wireframe = new THREE.LineSegments(
      wire,
      new THREE.LineBasicMaterial({ color: 0x202020, transparent: true, opacity: 0.5 })
    );
    this.group.add(this.wireframe);

    this.arrowPositions = new Float32Array(6 * n);
    this.arrowColors = new Float32Array(6 * n);
    const arrows = new THREE.BufferGeometry();
    arrows.setAttribute("position", new THREE.BufferAttribute(this.arrowPositions, 3));
    arrows.setAttribute("color", new THREE.BufferAttribute(this.arrowColors, 3));
    this.arrows = new THREE.LineSegments(
      arrows,
      new THREE.LineBasicMaterial({ vertexColors: true })
    );
    this.arrows.frustumCulled = false;
    this.group.add(this.arrows);

    this.sphere = new THREE.SphereGeometry(1, 10, 6);
    this.points = new THREE.InstancedMesh(
      this.sphere,
      new THREE.MeshLambertMaterial({ color: POINT_COLOR, transparent: true, opacity: 0.6 }),
      n
    );
    this.points.frustumCulled = false;
    this.group.add(this.points);
    this.pins = new THREE.InstancedMesh(
      this.sphere,
      new THREE.MeshLambertMaterial({ color: PIN_COLOR }),
      n
    );
    this.pins.count = 0;
    this.pins.frustumCulled = false;
    this.group.add(this.pins);

    const line = new THREE.BufferGeometry();
    line.setAttribute("position", new THREE.BufferAttribute(new Float32Array(6), 3));
    this.drag = new THREE.Line(line, new THREE.LineBasicMaterial({ color: DRAG_COLOR }));
    this.drag.visible = false;
    this.drag.frustumCulled = false;
    this.group.add(this.drag);
    this.colliders = new THREE.Group();
    this.group.add(this.colliders);

    this.state = null; // the last ExperimentState drawn
    this.segments = null; // the last histogram's vertex segments
  }

  /** Draw a state (positions, pins, drag, force arrows of `kind`). */
  setState(state, display, kind) {
    this.state = state;
    this.positions.set(state.positions);
    this.geometry.getAttribute("position").needsUpdate = true;
    this.geometry.computeVertexNormals();
    this.geometry.computeBoundingSphere();
    const m = new THREE.Matrix4();
    const r = display.pointRadius;
    const scale = new THREE.Vector3(r, r, r);
    const q = new THREE.Quaternion();
    const p = new THREE.Vector3();
    if (display.points) {
      for (let i = 0; i < this.vertexCount; i++) {
        p.fromArray(this.positions, 3 * i);
        this.points.setMatrixAt(i, m.compose(p, q, scale));
      }
      this.points.instanceMatrix.needsUpdate = true;
    }
    this.points.visible = display.points;
    const pinned = state.constrained_vertices;
    const pinScale = new THREE.Vector3(r * 1.6, r * 1.6, r * 1.6);
    for (let k = 0; k < pinned.length; k++) {
      p.fromArray(this.positions, 3 * pinned[k]);
      this.pins.setMatrixAt(k, m.compose(p, q, pinScale));
    }
    this.pins.count = pinned.length;
    this.pins.instanceMatrix.needsUpdate = true;
    const held = Number(state.drag_vertex);
    this.drag.visible = held >= 0;
    if (held >= 0) {
      const a = this.drag.geometry.getAttribute("position");
      a.setXYZ(0, this.positions[3 * held], this.positions[3 * held + 1], this.positions[3 * held + 2]);
      a.setXYZ(1, state.drag_target[0], state.drag_target[1], state.drag_target[2]);
      a.needsUpdate = true;
    }
    this.wireframe.visible = display.wireframe;
    this.drawArrows(display, kind);
  }

  drawArrows(display, kind) {
    const forces = this.state && this.state[`${kind}_force`];
    this.arrows.visible = display.arrows && forces && forces.length === 3 * this.vertexCount;
    if (!this.arrows.visible) return;
    let longest = 0;
    for (let i = 0; i < this.vertexCount; i++) {
      const f = Math.hypot(forces[3 * i], forces[3 * i + 1], forces[3 * i + 2]);
      if (f > longest && Number.isFinite(f)) longest = f;
    }
    const scale = longest > 0 ? (0.12 * display.extent) / longest : 0;
    const colors = this.mesh.geometry.getAttribute("color").array;
    for (let i = 0; i < this.vertexCount; i++) {
      for (let c = 0; c < 3; c++) {
        const x = this.positions[3 * i + c];
        const f = forces[3 * i + c];
        this.arrowPositions[6 * i + c] = x;
        this.arrowPositions[6 * i + 3 + c] = x + (Number.isFinite(f) ? f * scale : 0);
        this.arrowColors[6 * i + c] = colors[3 * i + c];
        this.arrowColors[6 * i + 3 + c] = colors[3 * i + c];
      }
    }
    this.arrows.geometry.getAttribute("position").needsUpdate = true;
    this.arrows.geometry.getAttribute("color").needsUpdate = true;
  }

  /** Colour the vertices by their histogram segment. */
  setSegments(segments, segmentCount) {
    if (segments.length !== this.vertexCount) return;
    this.segments = segments;
    const palette = segmentColors(segmentCount);
    const colors = this.geometry.getAttribute("color");
    for (let i = 0; i < this.vertexCount; i++) {
      const c = palette[Math.min(segments[i], segmentCount - 1)];
      colors.setXYZ(i, c.r, c.g, c.b);
    }
    colors.needsUpdate = true;
  }

  setColliders(colliders, visible) {
    this.colliders.clear();
    for (const c of colliders) {
      if (!c.enabled) continue;
      const geometry =
        c.shape === 0 ? new THREE.SphereGeometry(c.size, 32, 16) : new THREE.BoxGeometry(2 * c.size, 2 * c.size, 2 * c.size);
      const mesh = new THREE.Mesh(
        geometry,
        new THREE.MeshLambertMaterial({ color: COLLIDER_COLOR, transparent: true, opacity: 0.45 })
      );
      mesh.position.set(c.center[0], c.center[1], c.center[2]);
      this.colliders.add(mesh);
    }
    this.colliders.visible = visible;
  }

  /** The world position of a vertex (the experiment's own frame plus its display offset). */
  world(vertex) {
    return new THREE.Vector3().fromArray(this.positions, 3 * vertex).add(this.offset);
  }
}

export class View {
  constructor(canvas) {
    this.canvas = canvas;
    // A software renderer (SwiftShader: headless browsers, machines without a GPU) draws every
    // pixel on the CPU: no antialiasing there, so the page keeps up with the frames.
    this.software = /swiftshader|llvmpipe|software/i.test(rendererName(canvas));
    this.renderer = new THREE.WebGLRenderer({
      canvas,
      antialias: !this.software,
      preserveDrawingBuffer: true,
    });
    // and half the resolution: a quarter of the pixels to shade on the CPU
    this.renderer.setPixelRatio(this.software ? 0.5 : window.devicePixelRatio);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xf4f4f2);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, canvas);
    this.scene.add(new THREE.AmbientLight(0xffffff, 1.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -3, 5);
    this.scene.add(sun);
    this.experiments = [];
    this.display = { points: false, wireframe: false, arrows: false, colliders: true, pointRadius: 0.01, extent: 1 };
    this.raycaster = new THREE.Raycaster();
    this.resize();
    window.addEventListener("resize", () => this.resize());
  }

  resize() {
    const { clientWidth: w, clientHeight: h } = this.canvas;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / Math.max(h, 1);
    this.camera.updateProjectionMatrix();
  }

  /** A new scene: one group per experiment, laid out at i * spacing; the camera fits them. */
  setTopology(topology) {
    for (const e of this.experiments) this.scene.remove(e.group);
    const spacing = new THREE.Vector3(...topology.offsets);
    this.experiments = topology.experiments.map(
      (name, i) => new Experiment(name, i, spacing.clone().multiplyScalar(i), topology, this.scene)
    );
    const rest = topology.rest;
    const lo = new THREE.Vector3(Infinity, Infinity, Infinity);
    const hi = new THREE.Vector3(-Infinity, -Infinity, -Infinity);
    for (let i = 0; i < rest.length; i += 3) {
      lo.min(new THREE.Vector3(rest[i], rest[i + 1], rest[i + 2]));
      hi.max(new THREE.Vector3(rest[i], rest[i + 1], rest[i + 2]));
    }
    const size = hi.clone().sub(lo);
    const extent = Math.max(size.x, size.y, size.z, 1e-3);
    this.display.extent = extent;
    this.display.pointRadius = Math.max(extent / Math.sqrt(topology.vertexCount) / 4, extent * 2e-3);
    const center = lo.clone().add(hi).multiplyScalar(0.5);
    const last = spacing.clone().multiplyScalar(this.experiments.length - 1);
    const middle = center.clone().add(last.clone().multiplyScalar(0.5));
    const span = extent + last.length();
    // look across the row of experiments: from the side of the spacing, a little from above
    const up = new THREE.Vector3(0, 0, 1);
    let side = spacing.clone().cross(up);
    if (side.lengthSq() < 1e-12) side = new THREE.Vector3(0, -1, 0);
    side.normalize();
    if (side.y > 0 || (side.y === 0 && side.x < 0)) side.negate();
    const along = spacing.lengthSq() > 0 ? spacing.clone().normalize() : new THREE.Vector3(1, 0, 0);
    const eye = side.multiplyScalar(1.5).add(along.multiplyScalar(0.3)).add(up.multiplyScalar(0.8));
    this.controls.target.copy(middle);
    this.camera.position.copy(middle).add(eye.multiplyScalar(span));
    if (this.floor) this.scene.remove(this.floor);
    this.floor = null;
    const [lo0, hi0] = [topology.worldMin, topology.worldMax];
    if (hi0[0] > lo0[0] && hi0[2] > lo0[2]) {
      // the world box's floor, as a grid under the experiments
      const size = Math.max(span * 1.5, extent * 2);
      const grid = new THREE.GridHelper(size, 20, 0xb0b0b0, 0xd8d8d8);
      grid.rotation.x = Math.PI / 2;
      grid.position.set(middle.x, middle.y, lo0[2]);
      this.floor = grid;
      this.scene.add(grid);
    }
    this.camera.near = span / 1000;
    this.camera.far = span * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();
  }

  experiment(name) {
    return this.experiments.find((e) => e.name === name);
  }

  /** The nearest control point the ray through client pixel (x, y) hits: {experiment, vertex,
   * point} or null. */
  pick(x, y) {
    const ray = this.rayAt(x, y);
    const r = this.display.pointRadius;
    let best = null;
    const c = new THREE.Vector3();
    for (const e of this.experiments) {
      for (let v = 0; v < e.vertexCount; v++) {
        c.fromArray(e.positions, 3 * v).add(e.offset);
        const t = c.clone().sub(ray.origin).dot(ray.direction);
        if (t <= 0) continue;
        const d2 = ray.origin.clone().addScaledVector(ray.direction, t).distanceToSquared(c);
        if (d2 > r * r) continue;
        const hit = t - Math.sqrt(r * r - d2);
        if (!best || hit < best.distance) best = { experiment: e, vertex: v, distance: hit };
      }
    }
    return best;
  }

  rayAt(x, y) {
    const rect = this.canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((x - rect.left) / rect.width) * 2 - 1, -((y - rect.top) / rect.height) * 2 + 1);
    this.raycaster.setFromCamera(ndc, this.camera);
    return this.raycaster.ray;
  }

  /** The plane through a world point perpendicular to the camera ray (thesis 4.2.1). */
  dragPlane(point) {
    const normal = this.camera.position.clone().sub(point).normalize();
    return new THREE.Plane().setFromNormalAndCoplanarPoint(normal, point);
  }

  /** Where the ray through pixel (x, y) meets the plane, in world coordinates, or null. */
  onPlane(x, y, plane) {
    return this.rayAt(x, y).intersectPlane(plane, new THREE.Vector3());
  }

  /** Client pixel coordinates of a world point (the tests' way to point at a vertex). */
  project(point) {
    const rect = this.canvas.getBoundingClientRect();
    const p = point.clone().project(this.camera);
    return { x: rect.left + ((p.x + 1) / 2) * rect.width, y: rect.top + ((1 - p.y) / 2) * rect.height };
  }

  render() {
    this.controls.update();
    this.renderer.render(this.scene, this.camera);
  }
}
