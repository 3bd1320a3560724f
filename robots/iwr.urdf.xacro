<?xml version="1.0"?>
<!--
  The IWR hybrid robot as a URDF tree: a 4-DOF carriage (q1, q2 prismatic; q3, q4 revolute)
  carrying a 6-leg Stewart platform whose legs are cut open.  Geometry comes from a YAML config
  (robots/config/*.yaml), so one xacro serves several geometries:

      xacro iwr.urdf.xacro                                   (default: config/iwr.yaml)
      xacro iwr.urdf.xacro config:=config/thesis_dh.yaml prefix:=cell_

  Arguments: config = robot config YAML (a relative path is taken relative to this file's
  folder, as xacro.load_yaml does; give an absolute path otherwise); prefix = a string put in
  front of every link, joint and material name, to merge the robot into a work-cell URDF
  (iwr-calib itself loads the robot with the empty default prefix).

  Tree: world -(base)- S - q1 - q2 - q3 - q4 -(tip)- hexapod_base (H, {5})
        H - leg{i}_u1 - leg{i}_u2 - l{i} (prismatic, leg length) -(offset)- leg{i}_end     i = 1..6
        leg1_end - leg1_s1 - leg1_s2 - leg1_s3 (spherical joint B_1) - platform (= tool frame T)
  Loop closures (robots/iwr_loops.yaml): leg{i}_end meets platform_b{i} for i = 2..6.

  Inertias are placeholders (1 kg stubs on moving links, 1 g on frame links): the kinematics is
  what iwr-calib identifies, not the dynamics.  Collision shapes repeat the visual primitives.

  Conventions: SI units.  Universal-joint frames are oriented so that their z axis points from
  A_i to B_i at the home configuration (config `hexapod.home`): with every passive joint at zero,
  carriage readings zero and leg readings |A_i B_i|_home - offset_i, the loops are exactly closed.
  Joint offsets (model value = reading + offset) are folded into fixed joints right after their
  joint, so the URDF's joint values are the sensor readings.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="iwr">
  <xacro:arg name="config" default="config/iwr.yaml"/>
  <xacro:arg name="prefix" default=""/>
  <xacro:property name="cfg" value="${xacro.load_yaml(xacro.arg('config'))}"/>
  <xacro:property name="pfx" value="${python.str(xacro.arg('prefix'))}"/>
  <xacro:property name="hx" value="${cfg['hexapod']}"/>

  <!-- small 3-D algebra, in python expressions -->
  <xacro:property name="R3" value="${python.range(3)}"/>
  <xacro:property name="rotrpy" value="${lambda r: [[cos(r[2])*cos(r[1]), cos(r[2])*sin(r[1])*sin(r[0]) - sin(r[2])*cos(r[0]), cos(r[2])*sin(r[1])*cos(r[0]) + sin(r[2])*sin(r[0])], [sin(r[2])*cos(r[1]), sin(r[2])*sin(r[1])*sin(r[0]) + cos(r[2])*cos(r[0]), sin(r[2])*sin(r[1])*cos(r[0]) - cos(r[2])*sin(r[0])], [-sin(r[1]), cos(r[1])*sin(r[0]), cos(r[1])*cos(r[0])]]}"/>
  <xacro:property name="mv" value="${lambda M, v: [python.sum(M[i][k]*v[k] for k in R3) for i in R3]}"/>
  <xacro:property name="mm" value="${lambda A, B: [[python.sum(A[i][k]*B[k][j] for k in R3) for j in R3] for i in R3]}"/>
  <xacro:property name="tr" value="${lambda M: [[M[j][i] for j in R3] for i in R3]}"/>
  <xacro:property name="vadd" value="${lambda a, b: [a[i] + b[i] for i in R3]}"/>
  <xacro:property name="vsub" value="${lambda a, b: [a[i] - b[i] for i in R3]}"/>
  <xacro:property name="vnorm" value="${lambda a: sqrt(python.sum(x*x for x in a))}"/>
  <xacro:property name="rpyof" value="${lambda M: [atan2(M[2][1], M[2][2]), atan2(-M[2][0], sqrt(M[0][0]**2 + M[1][0]**2)), atan2(M[1][0], M[0][0])]}"/>
  <!-- rpy of a frame whose z axis is along u (rotation Rz(yaw) Ry(pitch)) -->
  <xacro:property name="zdir" value="${lambda u: [0.0, acos(max(-1.0, min(1.0, u[2]/vnorm(u)))), atan2(u[1], u[0])]}"/>
  <xacro:property name="axisvec" value="${python.dict(x=[1.0, 0.0, 0.0], y=[0.0, 1.0, 0.0], z=[0.0, 0.0, 1.0])}"/>
  <xacro:property name="fmt" value="${lambda v: ' '.join('%.17g' % python.float(x) for x in v)}"/>

  <!-- carriage joints in one form: from `joints` (generic) or `dh` (Paul convention) -->
  <xacro:property name="dhfix" value="${lambda r: python.dict(xyz=[r['a']*cos(r['theta']), r['a']*sin(r['theta']), r['d']], rpy=[r['alpha'], 0.0, r['theta']])}"/>
  <xacro:property name="dhrows" value="${cfg['carriage'].get('dh', [])}"/>
  <xacro:property name="joints" value="${cfg['carriage']['joints'] if 'joints' in cfg['carriage'] else [python.dict(name=r['name'], type=r['type'], axis='z', offset=r.get('offset', 0.0), range=r['range'], xyz=([0.0, 0.0, 0.0] if k == 0 else dhfix(dhrows[k-1])['xyz']), rpy=([0.0, 0.0, 0.0] if k == 0 else dhfix(dhrows[k-1])['rpy'])) for k, r in python.enumerate(dhrows)]}"/>
  <xacro:property name="tip" value="${cfg['carriage']['tip'] if 'joints' in cfg['carriage'] else dhfix(dhrows[3])}"/>

  <!-- hexapod home geometry -->
  <xacro:property name="Rhome" value="${rotrpy(hx['home']['rpy'])}"/>
  <xacro:property name="Bhome" value="${[vadd(hx['home']['xyz'], mv(Rhome, b)) for b in hx['B']]}"/>
  <xacro:property name="ulegs" value="${[vsub(Bhome[i], hx['A'][i]) for i in python.range(6)]}"/>
  <xacro:property name="Rleg1" value="${rotrpy(zdir(ulegs[0]))}"/>
  <!-- pose of T in the leg-1 ball frame (at B_1, oriented as leg 1 at home) -->
  <xacro:property name="ballT_R" value="${mm(tr(Rleg1), Rhome)}"/>
  <xacro:property name="ballT_p" value="${mv(tr(Rleg1), vsub(hx['home']['xyz'], Bhome[0]))}"/>

  <xacro:property name="vis" value="${cfg.get('visual', python.dict())}"/>
  <xacro:property name="leg_r" value="${vis.get('leg_radius', 0.022)}"/>

  <material name="${pfx}grey"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="${pfx}orange"><color rgba="0.95 0.55 0.1 1"/></material>
  <material name="${pfx}steel"><color rgba="0.8 0.8 0.85 1"/></material>
  <material name="${pfx}blue"><color rgba="0.2 0.4 0.8 1"/></material>

  <xacro:macro name="inertial_stub">
    <inertial><mass value="1.0"/><origin xyz="0 0 0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </xacro:macro>
  <!-- frame links (S, closure frames, tool, targets): a small mass so that every link has an inertia -->
  <xacro:macro name="inertial_frame">
    <inertial><mass value="0.001"/><origin xyz="0 0 0"/><inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>
  </xacro:macro>

  <!-- a visual primitive and the same shape as collision geometry -->
  <xacro:macro name="solid" params="xyz:='0 0 0' rpy:='0 0 0' material *shape">
    <visual>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <xacro:insert_block name="shape"/>
      <material name="${pfx}${material}"/>
    </visual>
    <collision>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <xacro:insert_block name="shape"/>
    </collision>
  </xacro:macro>

  <!-- a visual segment from the link origin to point p (link frame), as a cylinder -->
  <xacro:macro name="segment" params="p radius material">
    <xacro:if value="${vnorm(p) > 1e-6}">
      <xacro:solid xyz="${fmt([0.5*x for x in p])}" rpy="${fmt(zdir(p))}" material="${material}">
        <geometry><cylinder radius="${radius}" length="${vnorm(p)}"/></geometry>
      </xacro:solid>
    </xacro:if>
  </xacro:macro>

  <link name="${pfx}world"/>
  <joint name="${pfx}base" type="fixed">
    <parent link="${pfx}world"/>
    <child link="${pfx}S"/>
    <origin xyz="${fmt(cfg['base']['xyz'])}" rpy="${fmt(cfg['base']['rpy'])}"/>
  </joint>
  <link name="${pfx}S">
    <xacro:solid material="blue"><geometry><sphere radius="0.02"/></geometry></xacro:solid>
    <xacro:segment p="${joints[0]['xyz']}" radius="0.03" material="grey"/>
    <xacro:inertial_frame/>
  </link>

  <!-- carriage joint k (0-based) between carriage_{k} (S for k = 0) and carriage_{k+1} -->
  <xacro:macro name="carriage_joint" params="k">
    <xacro:property name="J" value="${joints[k]}"/>
    <xacro:property name="parent" value="${'S' if k == 0 else 'carriage_%d' % k}"/>
    <xacro:property name="nxt" value="${joints[k+1]['xyz'] if k &lt; 3 else tip['xyz']}"/>
    <xacro:property name="off" value="${J.get('offset', 0.0)}"/>
    <xacro:property name="ax" value="${axisvec[J['axis']]}"/>
    <joint name="${pfx}${J['name']}" type="${J['type']}">
      <parent link="${pfx}${parent}"/>
      <child link="${pfx}${J['name']}_moving"/>
      <origin xyz="${fmt(J['xyz'])}" rpy="${fmt(J['rpy'])}"/>
      <axis xyz="${fmt(ax)}"/>
      <limit lower="${J['range'][0]}" upper="${J['range'][1]}" effort="1000" velocity="1"/>
    </joint>
    <link name="${pfx}${J['name']}_moving"><xacro:inertial_stub/></link>
    <joint name="${pfx}${J['name']}_offset" type="fixed">
      <parent link="${pfx}${J['name']}_moving"/>
      <child link="${pfx}carriage_${k+1}"/>
      <xacro:if value="${J['type'] == 'prismatic'}">
        <origin xyz="${fmt([off*a for a in ax])}" rpy="0 0 0"/>
      </xacro:if>
      <xacro:if value="${J['type'] == 'revolute'}">
        <origin xyz="0 0 0" rpy="${fmt([off*a for a in ax])}"/>
      </xacro:if>
    </joint>
    <link name="${pfx}carriage_${k+1}">
      <xacro:solid material="orange"><geometry><sphere radius="0.035"/></geometry></xacro:solid>
      <xacro:segment p="${nxt}" radius="0.03" material="grey"/>
      <xacro:inertial_stub/>
    </link>
    <xacro:if value="${k &lt; 3}"><xacro:carriage_joint k="${k+1}"/></xacro:if>
  </xacro:macro>
  <xacro:carriage_joint k="0"/>

  <joint name="${pfx}tip" type="fixed">
    <parent link="${pfx}carriage_4"/>
    <child link="${pfx}hexapod_base"/>
    <origin xyz="${fmt(tip['xyz'])}" rpy="${fmt(tip['rpy'])}"/>
  </joint>
  <link name="${pfx}hexapod_base">
    <xacro:solid xyz="0 0 -0.015" material="grey">
      <geometry><cylinder radius="${1.08*python.max(vnorm(a) for a in hx['A'])}" length="0.03"/></geometry>
    </xacro:solid>
    <xacro:inertial_stub/>
  </link>

  <!-- leg i (1-based): universal joint at A_i, prismatic leg, end frame at B_i -->
  <xacro:macro name="leg" params="i">
    <xacro:property name="u" value="${ulegs[i-1]}"/>
    <xacro:property name="len0" value="${vnorm(u)}"/>
    <xacro:property name="off" value="${hx.get('leg_offsets', [0.0]*6)[i-1]}"/>
    <joint name="${pfx}leg${i}_u1" type="revolute">
      <parent link="${pfx}hexapod_base"/>
      <child link="${pfx}leg${i}_cross"/>
      <origin xyz="${fmt(hx['A'][i-1])}" rpy="${fmt(zdir(u))}"/>
      <axis xyz="1 0 0"/>
      <limit lower="-1.5" upper="1.5" effort="0" velocity="1"/>
    </joint>
    <link name="${pfx}leg${i}_cross"><xacro:inertial_stub/></link>
    <joint name="${pfx}leg${i}_u2" type="revolute">
      <parent link="${pfx}leg${i}_cross"/>
      <child link="${pfx}leg${i}_cylinder"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 1 0"/>
      <limit lower="-1.5" upper="1.5" effort="0" velocity="1"/>
    </joint>
    <link name="${pfx}leg${i}_cylinder">
      <xacro:solid xyz="0 0 ${0.5*0.8*len0}" material="grey">
        <geometry><cylinder radius="${leg_r}" length="${0.8*len0}"/></geometry>
      </xacro:solid>
      <xacro:inertial_stub/>
    </link>
    <joint name="${pfx}l${i}" type="prismatic">
      <parent link="${pfx}leg${i}_cylinder"/>
      <child link="${pfx}leg${i}_rod"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${hx['leg_range'][0]}" upper="${hx['leg_range'][1]}" effort="1000" velocity="0.1"/>
    </joint>
    <link name="${pfx}leg${i}_rod"><xacro:inertial_stub/></link>
    <joint name="${pfx}leg${i}_offset" type="fixed">
      <parent link="${pfx}leg${i}_rod"/>
      <child link="${pfx}leg${i}_end"/>
      <origin xyz="0 0 ${off}" rpy="0 0 0"/>
    </joint>
    <link name="${pfx}leg${i}_end">
      <xacro:solid xyz="0 0 ${-0.5*0.6*len0}" material="steel">
        <geometry><cylinder radius="${0.55*leg_r}" length="${0.6*len0}"/></geometry>
      </xacro:solid>
      <xacro:inertial_stub/>
    </link>
    <xacro:if value="${i &lt; 6}"><xacro:leg i="${i+1}"/></xacro:if>
  </xacro:macro>
  <xacro:leg i="1"/>

  <!-- spherical joint B_1 as three revolutes, carrying the moving platform -->
  <joint name="${pfx}leg1_s1" type="revolute">
    <parent link="${pfx}leg1_end"/><child link="${pfx}leg1_s1_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="1"/>
  </joint>
  <link name="${pfx}leg1_s1_link"><xacro:inertial_stub/></link>
  <joint name="${pfx}leg1_s2" type="revolute">
    <parent link="${pfx}leg1_s1_link"/><child link="${pfx}leg1_s2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="1"/>
  </joint>
  <link name="${pfx}leg1_s2_link"><xacro:inertial_stub/></link>
  <joint name="${pfx}leg1_s3" type="revolute">
    <parent link="${pfx}leg1_s2_link"/><child link="${pfx}leg1_ball"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="1"/>
  </joint>
  <link name="${pfx}leg1_ball"><xacro:inertial_stub/></link>
  <joint name="${pfx}platform_mount" type="fixed">
    <parent link="${pfx}leg1_ball"/><child link="${pfx}platform"/>
    <origin xyz="${fmt(ballT_p)}" rpy="${fmt(rpyof(ballT_R))}"/>
  </joint>
  <link name="${pfx}platform">
    <xacro:solid xyz="0 0 0.01" material="orange">
      <geometry><cylinder radius="${1.1*python.max(vnorm(b) for b in hx['B'])}" length="0.02"/></geometry>
    </xacro:solid>
    <xacro:solid xyz="0 0 0.06" material="blue">
      <geometry><cylinder radius="0.015" length="0.12"/></geometry>
    </xacro:solid>
    <xacro:inertial_stub/>
  </link>
  <joint name="${pfx}tool_joint" type="fixed">
    <parent link="${pfx}platform"/><child link="${pfx}tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="${pfx}tool"><xacro:inertial_frame/></link>

  <!-- platform-side closure frames at B_i (in T) -->
  <xacro:macro name="platform_b" params="i">
    <joint name="${pfx}platform_b${i}_joint" type="fixed">
      <parent link="${pfx}platform"/><child link="${pfx}platform_b${i}"/>
      <origin xyz="${fmt(hx['B'][i-1])}" rpy="0 0 0"/>
    </joint>
    <link name="${pfx}platform_b${i}"><xacro:inertial_frame/></link>
    <xacro:if value="${i &lt; 6}"><xacro:platform_b i="${i+1}"/></xacro:if>
  </xacro:macro>
  <xacro:platform_b i="1"/>
</robot>
