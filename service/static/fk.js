// Forward kinematics for a BVH skeleton.
//
// A joint's local transform is T · R: T is its OFFSET, except that any
// position channel it carries replaces that axis of the offset (a ROOT's
// Xposition is where the hips are, not an increment on the offset); R is the
// product of its rotation channels in the order the file lists them, as
// intrinsic rotations — "Zrotation Xrotation Yrotation" gives Rz · Rx · Ry.
// A point's world position is parent_world · (T · R) applied down the chain.

const AXES = { X: 0, Y: 1, Z: 2 };

function axisMatrix(axis, degrees) {
  const a = (degrees * Math.PI) / 180;
  const c = Math.cos(a);
  const s = Math.sin(a);
  // Row-major 3×3, column vectors.
  if (axis === 0) return [1, 0, 0, 0, c, -s, 0, s, c];
  if (axis === 1) return [c, 0, s, 0, 1, 0, -s, 0, c];
  return [c, -s, 0, s, c, 0, 0, 0, 1];
}

export function mul3(a, b) {
  const r = new Array(9);
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) {
      r[i * 3 + j] = a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j];
    }
  }
  return r;
}

function apply3(m, v) {
  return [
    m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
    m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
    m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
  ];
}

// The local rotation of one joint: product of the axis rotations in channel order.
export function localRotation(rotations) {
  let m = [1, 0, 0, 0, 1, 0, 0, 0, 1];
  for (const [axis, degrees] of rotations) m = mul3(m, axisMatrix(axis, degrees));
  return m;
}

// Build a rig from the JSON skeleton and the motion's channel list: for each
// joint, its parent index and where (which data row) each of its channels is.
export function buildRig(skeleton, channelNames) {
  const joints = skeleton.joints;
  const byName = new Map(joints.map((j, i) => [j.name, i]));
  const rowOf = new Map(channelNames.map((c, i) => [c, i]));
  const rig = joints.map((j) => {
    let parent = j.parent;
    if (typeof parent === "string") parent = byName.has(parent) ? byName.get(parent) : null;
    if (parent === undefined) parent = null;
    const rotations = [];
    const positions = [];
    for (const ch of j.channels || []) {
      const row = rowOf.has(`${j.name}.${ch}`) ? rowOf.get(`${j.name}.${ch}`) : -1;
      const axis = AXES[ch[0]];
      if (ch.endsWith("rotation")) rotations.push([axis, row]);
      else if (ch.endsWith("position")) positions.push([axis, row]);
    }
    return {
      name: j.name,
      parent,
      offset: (j.offset || [0, 0, 0]).map(Number),
      endSite: j.end_site ? j.end_site.map(Number) : null,
      rotations,
      positions,
    };
  });
  // Points: one per joint, then one per End Site; bones join a point to its parent's point.
  const bones = [];
  rig.forEach((j, i) => {
    if (j.parent !== null) bones.push([j.parent, i]);
  });
  let next = rig.length;
  rig.forEach((j, i) => {
    if (j.endSite) {
      j.endPoint = next;
      bones.push([i, next]);
      next += 1;
    }
  });
  return { joints: rig, bones, nPoints: next };
}

// World positions of every point for one frame: Float64Array(nPoints * 3).
export function poseAt(rig, data, frame) {
  const out = new Float64Array(rig.nPoints * 3);
  const worldR = new Array(rig.joints.length);
  const worldP = new Array(rig.joints.length);
  rig.joints.forEach((j, i) => {
    const t = j.offset.slice();
    for (const [axis, row] of j.positions) if (row >= 0) t[axis] = data[row][frame];
    const r = localRotation(j.rotations.map(([axis, row]) => [axis, row >= 0 ? data[row][frame] : 0]));
    let R;
    let P;
    if (j.parent === null) {
      R = r;
      P = t;
    } else {
      const pr = worldR[j.parent];
      const pp = worldP[j.parent];
      const d = apply3(pr, t);
      P = [pp[0] + d[0], pp[1] + d[1], pp[2] + d[2]];
      R = mul3(pr, r);
    }
    worldR[i] = R;
    worldP[i] = P;
    out.set(P, i * 3);
    if (j.endSite) {
      const d = apply3(R, j.endSite);
      out.set([P[0] + d[0], P[1] + d[1], P[2] + d[2]], j.endPoint * 3);
    }
  });
  return out;
}

// Every frame's pose, for playback and for fitting the view once.
export function allPoses(rig, data, nFrames) {
  const poses = new Array(nFrames);
  for (let f = 0; f < nFrames; f++) poses[f] = poseAt(rig, data, f);
  return poses;
}
