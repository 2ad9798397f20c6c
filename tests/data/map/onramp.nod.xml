<nodes>
  <node id="A" x="-400" y="0"/>
  <node id="M" x="0" y="0" type="priority"/>
  <node id="B" x="400" y="0"/>
  <node id="R" x="-300" y="-60"/>
</nodes>
