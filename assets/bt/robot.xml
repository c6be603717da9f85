<?xml version="1.0" encoding="UTF-8"?>
<!--
  The robot's behavior tree in BehaviorTree.CPP v4 XML: open it in Groot2, or read it as a Nav2
  tree. Tandem loads it into its bonsai-bt engine (crates/agents/src/bt/xml.rs says how each node
  maps); assets/bt/robot.ron is the same tree in bonsai's own RON form.

  ReactiveFallback / ReactiveSequence tick their children from the first one on every tick, so
  HumanNear is checked before anything else each tick and a running leaf further down is
  abandoned (and halted) the moment it is no longer reached. Every action answers SUCCESS at
  once when its effect already holds, so the work branch walks quickly through the done steps
  to the one still under way.

  Ports: the leaves that read the blackboard name the entry they read ({due_task}: the head of
  the due-task queue the executive fills; {human_near}: set by the safety monitor). The entries
  are fixed by the robot's skills; the loader checks that every remapping names them.
-->
<root BTCPP_format="4" main_tree_to_execute="Robot">
  <BehaviorTree ID="Robot">
    <ReactiveFallback name="robot">
      <!-- 1. Evade: the human is in the shared area or too close. -->
      <ReactiveSequence name="evade">
        <HumanNear human_near="{human_near}"/>
        <Evade/>
      </ReactiveSequence>
      <!-- 2. Work the current due task (the first one on the blackboard). -->
      <ReactiveSequence name="work">
        <HasDueTask task="{due_task}"/>
        <Pick task="{due_task}"/>
        <Transport task="{due_task}"/>
        <WaitForArea/>
        <Place task="{due_task}"/>
        <Retreat task="{due_task}"/>
        <FinishTask task="{due_task}"/>
      </ReactiveSequence>
      <!-- 3. Nothing to do: go home. -->
      <GoHome/>
    </ReactiveFallback>
  </BehaviorTree>

  <!-- What Groot2 needs to know of the leaves: their kind and their ports. -->
  <TreeNodesModel>
    <Condition ID="HumanNear">
      <input_port name="human_near" type="bool" default="{human_near}">the human is in the shared area or too close</input_port>
    </Condition>
    <Condition ID="HasDueTask">
      <input_port name="task" type="DueTask" default="{due_task}">the task being worked (the head of the due queue)</input_port>
    </Condition>
    <Action ID="Evade"/>
    <Action ID="Pick">
      <input_port name="task" type="DueTask" default="{due_task}">the task being worked (the head of the due queue)</input_port>
    </Action>
    <Action ID="Transport">
      <input_port name="task" type="DueTask" default="{due_task}">the task being worked (the head of the due queue)</input_port>
    </Action>
    <Action ID="WaitForArea"/>
    <Action ID="Place">
      <input_port name="task" type="DueTask" default="{due_task}">the task being worked (the head of the due queue)</input_port>
    </Action>
    <Action ID="Retreat">
      <input_port name="task" type="DueTask" default="{due_task}">the task being worked (the head of the due queue)</input_port>
    </Action>
    <Action ID="FinishTask">
      <inout_port name="task" type="DueTask" default="{due_task}">reported done and dropped from the due queue</inout_port>
    </Action>
    <Action ID="GoHome"/>
  </TreeNodesModel>
</root>
